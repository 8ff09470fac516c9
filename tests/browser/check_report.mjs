// Opens crossid report pages in Debian's headless chromium (through playwright-core) and fails
// unless each loads without a console error or page error, every figure drew data (the page's
// window.crossidReport), every plot canvas holds ink, the zoom of one linked time axis moves the
// others, and a screenshot of the page is not blank.
//   node tests/browser/check_report.mjs PAGE.html [PAGE.html ...] [--screenshot DIR]
// Exit status: 0 all pages pass, 1 one fails (each failure said on stderr), 2 bad usage.
import { chromium } from "playwright-core";
import { mkdirSync, statSync } from "node:fs";
import { basename, resolve } from "node:path";
import { pathToFileURL } from "node:url";

const args = process.argv.slice(2);
const pages = [];
let shots = null;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--screenshot") shots = args[++i];
  else pages.push(args[i]);
}
if (!pages.length) {
  console.error("usage: node check_report.mjs PAGE.html [PAGE.html ...] [--screenshot DIR]");
  process.exit(2);
}
if (shots) mkdirSync(shots, { recursive: true });

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
  ],
});
let failed = 0;
for (const path of pages) {
  const problems = [];
  const page = await browser.newPage({ viewport: { width: 1200, height: 900 } });
  page.on("console", (m) => {
    if (m.type() === "error") problems.push("console error: " + m.text());
  });
  page.on("pageerror", (e) => problems.push("page error: " + e.message));
  // The page must need nothing from the network: every request but the file itself is refused.
  await page.route("**/*", (route) => {
    if (route.request().url().startsWith("file:")) route.continue();
    else {
      problems.push("network request: " + route.request().url());
      route.abort();
    }
  });
  const t0 = Date.now();
  await page.goto(pathToFileURL(resolve(path)).href, { waitUntil: "load" });
  try {
    await page.waitForFunction(() => window.crossidReport && window.crossidReport.ready, null, { timeout: 30000 });
  } catch (e) {
    problems.push("the figures were not drawn within 30 s");
  }
  const ms = Date.now() - t0;
  const report = await page.evaluate(() => window.crossidReport || { figures: [], errors: ["no crossidReport"] });
  const declared = await page.evaluate(() => document.querySelectorAll("figure.plot").length);
  for (const e of report.errors) problems.push("figure error: " + e);
  if (report.figures.length !== declared)
    problems.push(`${report.figures.length} of ${declared} figures drawn`);
  for (const f of report.figures) if (!(f.points > 0)) problems.push(`figure ${f.id} (${f.name}) has no data`);
  // Ink on every plot's canvas: pixels that are not the background.
  const blank = await page.evaluate(() => {
    const out = [];
    document.querySelectorAll("figure.plot canvas").forEach((c, i) => {
      const ctx = c.getContext("2d");
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      let ink = 0;
      for (let k = 3; k < d.length; k += 16) if (d[k] > 0) ink++;
      if (ink < 20) out.push(i);
    });
    return out;
  });
  if (blank.length) problems.push(`blank canvases: ${blank.join(", ")}`);
  // Linked axes: a drag over the first plot of a linked group zooms every figure of its group.
  const linked = await page.evaluate(() => window.crossidReport.ranges && window.crossidReport.ranges());
  if (linked && linked.length > 1) {
    const over = page.locator(`#${linked[0].figure} .u-over`).first();
    await over.scrollIntoViewIfNeeded();
    const box = await over.boundingBox();
    await page.mouse.move(box.x + box.width * 0.3, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2, { steps: 5 });
    await page.mouse.move(box.x + box.width * 0.6, box.y + box.height / 2, { steps: 5 });
    await page.mouse.up();
    const after = await page.evaluate(() => window.crossidReport.ranges());
    const [a, b] = after;
    const same = (p, q) => Math.abs(p - q) <= 1e-6 * Math.max(1, Math.abs(p));
    if (!(a.zoomed && b.zoomed && same(a.min, b.min) && same(a.max, b.max)))
      problems.push(`zooming one linked time axis did not move the other: ${JSON.stringify(after.slice(0, 2))}`);
    const errors = await page.evaluate(() => window.crossidReport.errors.length);
    if (errors) problems.push("errors while zooming");
  }
  if (shots) {
    const file = `${shots}/${basename(path, ".html")}-${pages.indexOf(path)}.png`;
    await page.screenshot({ path: file, fullPage: false });
    const size = statSync(file).size;
    if (size < 20000) problems.push(`screenshot ${file} is ${size} bytes: blank?`);
  }
  const bytes = statSync(path).size;
  console.log(
    `${path}: ${report.figures.length} figures, ${report.figures.reduce((n, f) => n + f.points, 0)} points drawn, ` +
      `${(bytes / 1e6).toFixed(1)} MB, drawn in ${ms} ms${problems.length ? "" : ": ok"}`
  );
  for (const p of problems) console.error(`${path}: ${p}`);
  if (problems.length) failed++;
  await page.close();
}
await browser.close();
process.exit(failed ? 1 : 0);
