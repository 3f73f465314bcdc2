#!/usr/bin/env node
// Opens an MCAP log with a layout in a real Foxglove Studio web build (@foxglove/studio-base
// 1.48.0 from npm) in headless Debian chromium, driven by playwright-core, and reports what the
// viewer reports: its data-source problems and its topic list, as JSON on stdout.
//
// Usage: node scripts/foxglove_check.mjs LOG.mcap LAYOUT.json SCREENSHOT.png
//        node scripts/foxglove_check.mjs ws://127.0.0.1:8765 LAYOUT.json SCREENSHOT.png
//   (normally through scripts/foxglove_check.sh, which installs chromium and the npm packages)
// A ws:// URL is opened as a live Foxglove WebSocket data source instead of a file (no seek).
//
// Environment: CHROMIUM (default /usr/bin/chromium); FOXGLOVE_CHECK_SEEK (fraction of the log to
// seek to, by a click on the playback bar, before the screenshot; default 0.75);
// FOXGLOVE_CHECK_SETTLE_S (how long topics and problems must stay unchanged, default 5);
// FOXGLOVE_CHECK_TIMEOUT_S (default 120); FOXGLOVE_CHECK_TOPICS (comma-separated required topics,
// default: armlab's six).
//
// Exit status: 0 when no problem is listed and every required topic is there, 1 otherwise,
// 2 on bad usage or when the viewer could not be driven at all.

import { createReadStream, existsSync, readFileSync, statSync } from "node:fs";
import http from "node:http";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const pkgDir = path.join(here, "foxglove");
const nodeModules = path.join(pkgDir, "node_modules");

const REQUIRED_TOPICS = (process.env.FOXGLOVE_CHECK_TOPICS ??
  "/arm/joint_state,/arm/cartesian,/controller,/events,/tf,/scene")
  .split(",")
  .filter(Boolean);
const TIMEOUT_MS = Number(process.env.FOXGLOVE_CHECK_TIMEOUT_S ?? 120) * 1000;

function usage(msg) {
  if (msg) console.error(msg);
  console.error("usage: foxglove_check.mjs LOG.mcap LAYOUT.json SCREENSHOT.png");
  process.exit(2);
}

const [logPath, layoutPath, shotPath] = process.argv.slice(2);
if (!logPath || !layoutPath || !shotPath) usage();
const live = /^wss?:\/\//.test(logPath);
for (const p of live ? [layoutPath] : [logPath, layoutPath]) if (!existsSync(p)) usage(`no such file: ${p}`);
try {
  JSON.parse(readFileSync(layoutPath, "utf8"));
} catch (e) {
  usage(`layout is not JSON: ${e.message}`);
}

const { chromium } = await import(path.join(nodeModules, "playwright-core", "index.mjs"));

// ---------------------------------------------------------------------------------------------
// HTTP: one server for the web app, another (other origin, so CORS is exercised like a real
// remote file) for the log. Both answer Range requests.

const MIME = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".json": "application/json",
  ".wasm": "application/wasm",
  ".png": "image/png",
  ".ttf": "font/ttf",
  ".woff2": "font/woff2",
  ".mcap": "application/octet-stream",
};

function sendFile(req, res, file, extraHeaders = {}) {
  let st;
  try {
    st = statSync(file);
    if (!st.isFile()) throw new Error("not a file");
  } catch {
    res.writeHead(404, extraHeaders);
    res.end("not found");
    return;
  }
  const headers = {
    "Content-Type": MIME[path.extname(file)] ?? "application/octet-stream",
    "Accept-Ranges": "bytes",
    "Cache-Control": "no-store",
    "Last-Modified": st.mtime.toUTCString(),
    ...extraHeaders,
  };
  const range = req.headers.range;
  const m = range && /^bytes=(\d*)-(\d*)$/.exec(range.trim());
  if (range && !m) {
    res.writeHead(416, { ...headers, "Content-Range": `bytes */${st.size}` });
    res.end();
    return;
  }
  let start = 0;
  let end = st.size - 1;
  let status = 200;
  if (m) {
    if (m[1] === "") {
      start = Math.max(0, st.size - Number(m[2]));
    } else {
      start = Number(m[1]);
      if (m[2] !== "") end = Math.min(end, Number(m[2]));
    }
    if (start > end || start >= st.size) {
      res.writeHead(416, { ...headers, "Content-Range": `bytes */${st.size}` });
      res.end();
      return;
    }
    status = 206;
    headers["Content-Range"] = `bytes ${start}-${end}/${st.size}`;
  }
  headers["Content-Length"] = String(end - start + 1);
  res.writeHead(status, headers);
  if (req.method === "HEAD") {
    res.end();
    return;
  }
  const stream = createReadStream(file, { start, end });
  stream.on("error", () => res.destroy());
  res.on("close", () => stream.destroy());
  stream.pipe(res);
}

function listen(handler) {
  return new Promise((resolve) => {
    const srv = http.createServer(handler);
    srv.listen(0, "127.0.0.1", () => resolve(srv));
  });
}

const appRoutes = [
  ["/assets/", path.join(nodeModules, "@foxglove", "studio-base", "assets")],
  ["/react/", path.join(nodeModules, "react", "umd")],
  ["/react-dom/", path.join(nodeModules, "react-dom", "umd")],
  ["/armlab/", path.join(pkgDir, "web")],
];
const appServer = await listen((req, res) => {
  const url = new URL(req.url, "http://x");
  const p = decodeURIComponent(url.pathname);
  if (p === "/" || p === "/index.html") return sendFile(req, res, path.join(pkgDir, "web", "index.html"));
  if (p === "/armlab/layout.json") return sendFile(req, res, path.resolve(layoutPath));
  for (const [prefix, dir] of appRoutes) {
    if (p.startsWith(prefix)) {
      const file = path.join(dir, path.normalize(p.slice(prefix.length)));
      if (!file.startsWith(dir)) break;
      return sendFile(req, res, file);
    }
  }
  res.writeHead(404);
  res.end("not found");
});
const CORS = {
  "Access-Control-Allow-Origin": "*",
  "Access-Control-Allow-Headers": "Range",
  "Access-Control-Expose-Headers": "Accept-Ranges, Content-Length, Content-Range, ETag, Last-Modified",
};
const logName = path.basename(logPath).endsWith(".mcap") ? path.basename(logPath) : "log.mcap";
const logServer = await listen((req, res) => {
  if (req.method === "OPTIONS") {
    res.writeHead(204, { ...CORS, "Access-Control-Allow-Methods": "GET, HEAD, OPTIONS" });
    return res.end();
  }
  const p = decodeURIComponent(new URL(req.url, "http://x").pathname);
  if (p === `/${logName}`) return sendFile(req, res, path.resolve(logPath), CORS);
  res.writeHead(404, CORS);
  res.end("not found");
});
const appPort = appServer.address().port;
const logPort = logServer.address().port;
const logUrl = `http://127.0.0.1:${logPort}/${encodeURIComponent(logName)}`;

// ---------------------------------------------------------------------------------------------
// Browser

const profileDir = (await import("node:fs")).mkdtempSync(path.join((await import("node:os")).tmpdir(), "foxglove-check-"));
// launchPersistentContext is playwright's way to pass a (fresh) --user-data-dir.
const context = await chromium.launchPersistentContext(profileDir, {
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  headless: true,
  // playwright adds --headless itself; the rest keeps chromium off the (closed) network.
  args: [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    // With --disable-gpu, recent chromium only gives WebGL (the 3D panel) through SwiftShader
    // when it is asked for explicitly.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
  ],
  viewport: { width: 1600, height: 1000 },
  deviceScaleFactor: 1,
});

let exitCode = 2;
// Console errors are diagnostics only (the verdict comes from what the viewer lists); repeats
// are counted rather than listed.
function summarize(lines) {
  const counts = new Map();
  for (const l of lines) {
    const key = l.replace(/\s+at [\s\S]*$/, "").slice(0, 300);
    counts.set(key, (counts.get(key) ?? 0) + 1);
  }
  return [...counts].slice(0, 20).map(([text, n]) => (n > 1 ? `${text} (x${n})` : text));
}
const consoleErrors = [];
const report = {
  viewer: "@foxglove/studio-base@1.48.0",
  source: live ? logPath : path.resolve(logPath),
  layout: path.resolve(layoutPath),
};
try {
  // Only our two loopback servers are reachable; anything else the app tries is refused at once.
  await context.route(/.*/, (route) => {
    const u = new URL(route.request().url());
    if (u.hostname === "127.0.0.1" && (u.port === String(appPort) || u.port === String(logPort))) {
      return route.continue();
    }
    if (live && u.host === new URL(logPath).host) return route.continue();
    return route.abort("blockedbyclient");
  });
  const page = await context.newPage();
  page.on("console", (msg) => {
    if (msg.type() === "error") consoleErrors.push(msg.text().slice(0, 500));
  });
  page.on("pageerror", (err) => consoleErrors.push(`pageerror: ${String(err).slice(0, 500)}`));

  const appUrl = new URL(`http://127.0.0.1:${appPort}/`);
  appUrl.searchParams.set("ds", live ? "foxglove-websocket" : "remote-file");
  appUrl.searchParams.set("ds.url", live ? logPath : logUrl);
  appUrl.searchParams.set("layoutId", "armlab");
  report.url = appUrl.href;
  await page.goto(appUrl.href, { waitUntil: "load", timeout: TIMEOUT_MS });
  await page.waitForFunction(
    () => /^(rendered|failed)/.test(document.body.dataset.armlabStatus ?? ""),
    null,
    { timeout: TIMEOUT_MS },
  );
  const st = await page.evaluate(() => document.body.dataset.armlabStatus);
  if (st !== "rendered") throw new Error(`web root: ${st}`);

  // Wait until the data source is open: the topic list shows topics (or says it has none), the
  // player reports an error, or a problem is listed (e.g. a live connection that failed).
  await page.waitForFunction(
    () =>
      document.querySelector("[data-topic-stat='count']") != undefined ||
      /No topics available|An error occurred/.test(document.body.innerText) ||
      [...document.querySelectorAll("[role=tab]")].some((t) => /^Problems\s*\d/.test(t.textContent)),
    null,
    { timeout: TIMEOUT_MS },
  );
  // Then until topics and the problem count have been stable for a while (the whole log is read
  // in the background for the plots); live, until the message counts have stopped changing too
  // (the run is over).
  const snapshot = () =>
    page.evaluate((withCounts) => {
      const tab = [...document.querySelectorAll("[role=tab]")].find((t) => t.textContent.startsWith("Problems"));
      const topics = [...document.querySelectorAll("[data-topic-stat='count']")].map((e) =>
        withCounts ? `${e.dataset.topic} ${e.textContent}` : e.dataset.topic,
      );
      return JSON.stringify([tab?.textContent ?? "", topics]);
    }, live);
  let last = await snapshot();
  let stableSince = Date.now();
  const settleMs = Number(process.env.FOXGLOVE_CHECK_SETTLE_S ?? 5) * 1000;
  const deadline = Date.now() + TIMEOUT_MS;
  while (Date.now() - stableSince < settleMs && Date.now() < deadline) {
    await page.waitForTimeout(500);
    const now = await snapshot();
    if (now !== last) {
      last = now;
      stableSince = Date.now();
    }
  }

  // Seek (click on the playback bar) so the 3D panel shows the arm mid-run.
  const slider = page.locator("[class*='Slider-root']").first();
  const seekFraction = Number(process.env.FOXGLOVE_CHECK_SEEK ?? 0.75);
  if (!live && (await slider.count()) > 0) {
    const box = await slider.boundingBox();
    if (box) {
      await page.mouse.click(box.x + box.width * seekFraction, box.y + box.height / 2);
      report.seekFraction = seekFraction;
    }
  }
  await page.waitForTimeout(3000);
  report.currentTime = await page
    .locator("[data-testid='PlaybackTime-text'] input")
    .first()
    .inputValue({ timeout: 2000 })
    .catch(() => undefined);

  // Data source info (start/end time) as the sidebar shows it.
  report.dataSource = await page.evaluate(() => {
    const text = document.body.innerText;
    const grab = (label) => new RegExp(label + "\\s*\\n\\s*([^\\n]+)").exec(text)?.[1]?.trim();
    return { start: grab("START TIME"), end: grab("END TIME"), duration: grab("DURATION") };
  });

  // Topic list (Topics tab).
  await page.getByRole("tab", { name: /^Topics/ }).click();
  await page.waitForTimeout(500);
  const readTopics = () =>
    page.evaluate(() =>
      [...document.querySelectorAll("[data-topic-stat='count']")].map((el) => {
        const li = el.closest("li");
        const schema = li?.querySelector(".MuiListItemText-secondary")?.getAttribute("title") ?? undefined;
        const freq = li?.querySelector("[data-topic-stat='frequency']")?.textContent;
        return { topic: el.dataset.topic, schema, count: el.textContent, frequency: freq };
      }),
    );
  report.topics = await readTopics();
  if (report.topics.length === 0) {
    report.topicListText = await page.evaluate(() =>
      /No topics available|An error occurred|No data source selected/.exec(document.body.innerText)?.[0],
    );
  }

  // Problems tab: every listed problem, with the details its dialog shows.
  await page.getByRole("tab", { name: /^Problems/ }).click();
  await page.waitForTimeout(500);
  const problemButtons = page.locator(".MuiTabs-root + hr ~ div .MuiListItemButton-root, .MuiTabs-root ~ div .MuiListItemButton-root");
  const nProblems = await problemButtons.count();
  report.problems = [];
  for (let i = 0; i < nProblems; i++) {
    const btn = problemButtons.nth(i);
    const message = (await btn.innerText()).trim();
    const severity = await btn.evaluate((el) =>
      el.querySelector("[data-testid='ErrorOutlineOutlinedIcon']")
        ? "error"
        : el.querySelector("[data-testid='WarningIcon']")
        ? "warn"
        : el.querySelector("[data-testid='InfoOutlinedIcon']")
        ? "info"
        : undefined,
    );
    let details;
    try {
      await btn.click();
      const dialog = page.getByRole("dialog").last();
      await dialog.waitFor({ timeout: 3000 });
      // Message, then the error text; the stack frames are left out.
      details = (await dialog.innerText())
        .split("\n")
        .map((l) => l.trim())
        .filter((l) => l && !l.startsWith("at ") && l !== message)
        .filter((l) => !/^(Dismiss|Close|OK)$/i.test(l))
        .slice(0, 4)
        .join("\n");
      await page.keyboard.press("Escape");
      await dialog.waitFor({ state: "detached", timeout: 3000 }).catch(() => {});
    } catch {
      /* the list entry is enough */
    }
    report.problems.push({ severity, message, details });
  }
  report.noProblemsText = nProblems === 0
    ? await page.evaluate(() => (/No problems found/.test(document.body.innerText) ? "No problems found" : undefined))
    : undefined;

  const listed = new Set(report.topics.map((t) => t.topic));
  report.requiredTopics = REQUIRED_TOPICS;
  report.missingTopics = REQUIRED_TOPICS.filter((t) => !listed.has(t));

  // Screenshot: with the Problems tab open when there are problems, the Topics tab otherwise.
  if (nProblems === 0) await page.getByRole("tab", { name: /^Topics/ }).click();
  await page.mouse.move(0, 0);
  await page.waitForTimeout(1000);
  // The list as the screenshot shows it (the counts are redrawn when the tab is shown again).
  if (nProblems === 0) report.topics = await readTopics();
  await page.screenshot({ path: shotPath });
  report.screenshot = path.resolve(shotPath);

  report.ok = report.problems.length === 0 && report.missingTopics.length === 0 && report.noProblemsText != undefined;
  exitCode = report.ok ? 0 : 1;
  report.consoleErrors = summarize(consoleErrors);
  console.log(JSON.stringify(report, null, 2));
} catch (err) {
  report.error = String(err && err.stack ? err.stack : err);
  report.ok = false;
  report.consoleErrors = summarize(consoleErrors);
  console.log(JSON.stringify(report, null, 2));
  exitCode = 2;
} finally {
  await context.close().catch(() => {});
  appServer.close();
  logServer.close();
  (await import("node:fs")).rmSync(profileDir, { recursive: true, force: true });
}
process.exit(exitCode);
