//! `run` and `compare`: one scenario, one or several controllers, logs and the live view.

use super::super::args::{LiveArgs, ScenarioArgs};
use super::super::progress::ProgressSink;
use super::super::{check_signal, stop_flag};
use super::outputs::{exporter, interrupted_or, output_file, output_files, print};
use crate::control::ControllerId;
use crate::error::{Error, Result};
use crate::experiment::{self, Parallel};
use crate::log::live::{LiveServer, LiveSink};
use crate::log::{self, LogOptions, McapSink};
use crate::output::{Exporter, Markdown};
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::Scenario;
use crate::sim::{Sink, Summary};
use anyhow::anyhow;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// An MCAP sink, its creation failure as bad input (the output cannot be written).
fn mcap_sink<const N: usize>(
    path: &Path,
    sc: &Scenario,
    controller: ControllerId,
    opts: LogOptions,
) -> Result<McapSink<N>> {
    McapSink::<N>::create_with(path, sc, controller, opts)
        .map_err(|e| Error::input(format!("{e:#}")))
}

/// Run one controller with a progress bar, logging to `out` if given and serving it live if
/// asked (the server is handed back, still serving, after a run that was not interrupted).
pub(super) fn run_one(
    sc: &Scenario,
    controller: &ControllerSpec,
    out: Option<&Path>,
    opts: LogOptions,
    live: &LiveArgs,
) -> Result<(Summary, Option<LiveServer>)> {
    crate::with_links!(sc.links(), |N| run_one_of::<N>(
        sc, controller, out, opts, live
    ))
}

/// [`run_one`] on an arm of N links.
fn run_one_of<const N: usize>(
    sc: &Scenario,
    controller: &ControllerSpec,
    out: Option<&Path>,
    opts: LogOptions,
    live: &LiveArgs,
) -> Result<(Summary, Option<LiveServer>)> {
    let stop = stop_flag();
    // The server first: an address that cannot be served is bad input, and nothing is written.
    if let Some(addr) = live.live.filter(|a| !a.ip().is_loopback()) {
        eprintln!(
            "armlab: warning: --live {addr} serves the run, unauthenticated, to anyone who can reach this address; --live 127.0.0.1:PORT keeps it on this machine"
        );
    }
    let mut server = match live.live {
        Some(addr) => Some(
            LiveServer::bind(
                addr,
                log::message::channels_for::<N>(&log::scene::ArmDrawing::of(sc))?,
            )
            .map_err(|e| Error::input(format!("--live {addr}: {e:#}")))?,
        ),
        None => None,
    };
    let mut progress = ProgressSink::new(sc.timing.duration_s);
    let mut file = match out {
        Some(path) => Some(mcap_sink::<N>(path, sc, controller.id(), opts)?),
        None => None,
    };
    let mut viewer = match &server {
        Some(s) => {
            eprintln!(
                "armlab: serving the run on ws://{} (Foxglove WebSocket)",
                s.addr()
            );
            Some(LiveSink::<N>::new(
                s,
                sc,
                live.live_speed,
                opts.log_every,
                Some(&stop),
            )?)
        }
        None => None,
    };
    if let Some(s) = server.as_ref().filter(|_| live.live_wait) {
        eprintln!("armlab: waiting for a viewer to subscribe");
        // A signal while waiting: the run below stops at once and the log is still finalised.
        s.wait_for_viewer(&stop);
    }
    let mut sinks: Vec<&mut dyn Sink<N>> = vec![&mut progress];
    sinks.extend(file.as_mut().map(|f| f as &mut dyn Sink<N>));
    sinks.extend(viewer.as_mut().map(|v| v as &mut dyn Sink<N>));
    let outcome = experiment::run_scenario(sc, controller, &mut sinks, Some(&stop))?;
    drop(sinks);
    drop(file);
    drop(viewer);
    if let Some(why) = &outcome.divergence {
        eprintln!(
            "armlab: {} diverged at {}: {why}",
            controller.name(),
            sc.name
        );
    }
    if outcome.interrupted {
        if let Some(s) = server.take() {
            stop_serving(s);
        }
        let what = match out {
            Some(p) => format!("the log {} was finalised", p.display()),
            None => "nothing was written".into(),
        };
        check_signal(&what)?;
    }
    Ok((outcome.summary, server))
}

/// After the run: keep serving until a signal, then close every connection. A signal here is
/// the normal end of a live session, so the command still succeeds.
fn linger(server: LiveServer) {
    let stop = stop_flag();
    eprintln!(
        "armlab: the run is over; still serving ws://{} until Ctrl-C",
        server.addr()
    );
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    stop_serving(server);
}

fn stop_serving(server: LiveServer) {
    let dropped = server.dropped();
    server.shutdown();
    if dropped > 0 {
        eprintln!("armlab: {dropped} live message(s) dropped for viewers that fell behind");
    }
    eprintln!("armlab: live server stopped");
}

/// `armlab run`.
pub fn run(
    reg: &Registry,
    scenario: &ScenarioArgs,
    controller: Option<&str>,
    out: Option<&Path>,
    opts: LogOptions,
    json: bool,
    live: &LiveArgs,
) -> Result<()> {
    let sc = scenario.load(reg)?;
    if let Some(p) = out {
        output_file(p)?;
    }
    let controller = reg.find(controller.unwrap_or(&sc.controller.scheme))?;
    reg.check(&sc, &scenario.file_name(), std::slice::from_ref(controller))?;
    let (summary, server) = run_one(&sc, controller, out, opts, live)?;
    if json {
        print(&serde_json::to_string(&summary).expect("summaries serialise"))?;
    } else {
        print(&Markdown.summaries(std::slice::from_ref(&summary)))?;
    }
    if let Some(s) = server {
        linger(s);
    }
    if summary.diverged {
        return Err(Error::Run(anyhow!("the run diverged")));
    }
    Ok(())
}

/// `armlab compare`.
pub fn compare(
    reg: &Registry,
    scenario: &ScenarioArgs,
    controllers: &[Arc<ControllerSpec>],
    out_dir: Option<&Path>,
    opts: LogOptions,
    batch: usize,
    json: bool,
) -> Result<()> {
    let sc = scenario.load(reg)?;
    reg.check(&sc, &scenario.file_name(), controllers)?;
    let stop = stop_flag();
    let par = Parallel {
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let cases = experiment::every_controller(&sc, controllers);
    let stem = sc.file_stem();
    let log_name = |s: &ControllerSpec| format!("{stem}_{}.mcap", s.name());
    if let Some(dir) = out_dir {
        let names: Vec<String> = controllers.iter().map(|c| log_name(c)).collect();
        output_files(dir, &names)?;
    }
    let rows = crate::with_links!(sc.links(), |N| match out_dir {
        Some(dir) => experiment::summaries_with::<N, _, _>(&cases, par, |i| {
            let s = cases[i].controller;
            let path = dir.join(log_name(s));
            McapSink::<N>::create_with(&path, &sc, s.id(), opts)
        }),
        None => experiment::summaries_with::<N, (), _>(&cases, par, |_| Ok(())),
    });
    let rows = interrupted_or(rows, "every log written so far was finalised")?;
    if !json {
        print(&format!("scenario: {}", sc.name))?;
    }
    print(&exporter(json).summaries(&rows))
}
