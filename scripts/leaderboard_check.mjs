#!/usr/bin/env node
// Opens a benchmark leaderboard page (armlab benchmark --out-dir DIR writes DIR/leaderboard.html)
// from disk in headless Debian chromium, driven by playwright-core, and checks what a reader
// would see: no console error, no page error, no request for anything outside the file; the
// table with a row per entry; every chart drawn (a profile per entry, an interval per entry and
// aggregate, a heatmap cell per entry and scenario, margin bars); and the table sorting when a
// header is clicked. Prints a JSON report and saves a full-page screenshot.
//
// Usage: node scripts/leaderboard_check.mjs DIR/leaderboard.html DIR/results.json SCREENSHOT.png
//   (normally through scripts/leaderboard_check.sh, which installs chromium and playwright-core)
// Exit status: 0 when every check holds, 1 when one fails, 2 on bad usage or a browser that
// could not be driven.

import { existsSync, readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const [page, resultsPath, shot] = process.argv.slice(2);
if (!page || !resultsPath || !shot || !existsSync(page) || !existsSync(resultsPath)) {
  console.error("usage: leaderboard_check.mjs leaderboard.html results.json SCREENSHOT.png");
  process.exit(2);
}
const results = JSON.parse(readFileSync(resultsPath, "utf8"));
const entries = results.meta.entries.length;
const scenarios = results.meta.scenarios.length;
const { chromium } = await import(
  path.join(here, "foxglove", "node_modules", "playwright-core", "index.mjs")
);

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
  ],
});
const problems = [];
try {
  const ctx = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  const tab = await ctx.newPage();
  tab.on("console", (m) => {
    if (m.type() === "error" || m.type() === "warning") problems.push(`console ${m.type()}: ${m.text()}`);
  });
  tab.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  const url = pathToFileURL(path.resolve(page)).href;
  tab.on("request", (r) => {
    if (r.url() !== url) problems.push(`the page fetched ${r.url()}`);
  });
  await tab.goto(url, { waitUntil: "load" });
  try {
    await tab.waitForSelector("body[data-ready='1']", { state: "attached", timeout: 15000 });
  } catch {
    problems.push("the page's script did not finish (body[data-ready] never set)");
  }
  const count = (sel) => tab.locator(sel).count();
  const got = {
    rows: await count("#board tbody tr"),
    profiles: await count("#profiles polyline.profile"),
    bands: await count("#profiles polygon.band"),
    intervals: await count("#aggregates rect.ci"),
    cells: await count("#heatmap rect.cell"),
    margin_bars: await count("#margins rect.bar"),
    improvement_cells: await count("#improvement td"),
  };
  const want = {
    rows: entries,
    profiles: entries,
    bands: entries,
    intervals: 3 * entries,
    cells: entries * scenarios,
    improvement_cells: entries * entries,
  };
  for (const [k, v] of Object.entries(want)) {
    if (got[k] !== v) problems.push(`${k}: ${got[k]} drawn, ${v} expected`);
  }
  if (got.margin_bars < 1) problems.push("no margin bar drawn");
  // Every profile has points inside its chart, not NaN.
  const bad = await tab.evaluate(() =>
    [...document.querySelectorAll("#profiles polyline.profile")].filter((p) =>
      /NaN|Infinity/.test(p.getAttribute("points")),
    ).length,
  );
  if (bad) problems.push(`${bad} profiles hold NaN or infinite points`);
  // Sorting: a click on "entry" orders the rows by name.
  const names = async () => tab.$$eval("#board tbody tr", (rs) => rs.map((r) => r.cells[1].getAttribute("data-v")));
  if (got.rows > 1) {
    await tab.click("#board th:nth-child(2)");
    const sorted = await names();
    const expect = [...sorted].sort((a, b) => a.localeCompare(b));
    if (JSON.stringify(sorted) !== JSON.stringify(expect)) problems.push(`sorting by entry gave ${sorted}`);
    await tab.click("#board th:nth-child(1)");
  }
  await tab.screenshot({ path: shot, fullPage: true });
  console.log(JSON.stringify({ page, entries, scenarios, got, problems }, null, 1));
} catch (e) {
  console.error(`leaderboard_check: ${e.stack ?? e}`);
  await browser.close();
  process.exit(2);
}
await browser.close();
process.exit(problems.length ? 1 : 0);
