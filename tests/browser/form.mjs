// The web form in a real browser: headless Chromium (Debian's package) driven by
// playwright-core. Run by .ci/run against a running server:
//   GAINTUNE_URL=http://127.0.0.1:8080 node tests/browser/form.mjs
// With GAINTUNE_TOKEN_URL and GAINTUNE_TEST_TOKEN (a second server that needs that
// token; .ci/browser starts one), the token's handling is checked too.
// Screenshots go to target/browser/ (result, error, urdf, panda, token, cancelled,
// decentralised, task_space .png, and single plots: pelican-plot-*, plot-* (the
// Panda's), decentralised-plot-*, task_space-plot-* .png).
//
// What it checks (issue #14): tune the Pelican preset and find the gains, the
// condition table and the plots; a bad value is shown by its field with every other
// value kept, also after a reload; a URDF file is uploaded, read and tuned; a long
// tune is cancelled from the page and the server's work slot is freed.
// Issue #27: the plots span the page, their legends outside the data; switching from
// the preset to the Panda's URDF clears the preset's target and limits and says so;
// Read URDF offers every link and takes the 7-joint arm; the result names the chain;
// the token is kept in the page's memory between results, never in the URL, storage
// or the page's HTML, and a reload forgets it.

import { chromium } from "playwright-core";
import { mkdirSync, readFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const base = process.env.GAINTUNE_URL || "http://127.0.0.1:8080";
const shots = join(root, "target", "browser");
mkdirSync(shots, { recursive: true });

let failures = 0;
function check(cond, what) {
  if (cond) {
    console.log(`ok   ${what}`);
  } else {
    failures += 1;
    console.log(`FAIL ${what}`);
  }
}

async function metric(name) {
  const text = await (await fetch(`${base}/metrics`)).text();
  const line = text.split("\n").find((l) => l.startsWith(`${name} `));
  return line ? Number(line.split(" ")[1]) : NaN;
}

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
  ],
});
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  page.setDefaultTimeout(60_000);
  // Each plot of the result on its own, to look at (the whole run's are folded).
  const figures = async (prefix) => {
    for (const id of ["plot-q", "plot-u", "plot-v", "plot-e", "plot-front"]) {
      const fig = await page.$(`#${id}`);
      if (fig) await fig.screenshot({ path: join(shots, `${prefix}${id}.png`) });
    }
  };

  // 1. The Pelican preset, PID with gravity compensation: tune.
  await page.goto(`${base}/`);
  await page.evaluate(() => localStorage.clear());
  await page.goto(`${base}/`);
  await page.check("input[name=mode][value=tune]");
  await page.check("input[name=source][value=preset]");
  await page.selectOption("#preset", "pelican");
  await page.selectOption("#law", "pid_gravity_compensation");
  await page.fill("#q_d", "0.5, 0.4");
  await page.fill("#u_max", "150, 15");
  await page.click("#run");
  await page.waitForSelector("#verdict");
  check((await page.textContent("#verdict")).includes("Certified"), "the Pelican is certified");
  const gainRows = await page.$$eval("#gains tbody tr", (rows) => rows.map((r) => r.textContent));
  check(gainRows.length === 2 && gainRows[0].includes("joint1") && gainRows[1].includes("joint2"),
    `gains by joint name (${gainRows.length} rows)`);
  const gainsNumbers = await page.$$eval("#gains tbody td", (cells) => cells.map((c) => Number(c.textContent)));
  check(gainsNumbers.length === 6 && gainsNumbers.every((x) => Number.isFinite(x) && x > 0),
    "six positive gains (K_P, K_D, K_I per joint)");
  const holds = await page.$$eval("#conditions [aria-label=holds]", (e) => e.length);
  const fails = await page.$$eval("#conditions [aria-label=fails]", (e) => e.length);
  check(holds >= 4 && fails === 0, `the condition table: ${holds} ✓, ${fails} ✗`);
  const plots = await page.$$eval("figure svg", (e) => e.length);
  check(plots >= 3, `${plots} SVG plots (q, u, V${plots > 3 ? ", front" : ""})`);
  for (const id of ["plot-q", "plot-u", "plot-v"]) {
    check(await page.isVisible(`#${id} svg`), `${id} is drawn`);
  }
  check(page.url().includes("q_d=0.5"), "the form's state is in the URL");
  // Issue #27: the plots are as wide as the result, their legends right of the data.
  const widths = await page.evaluate(() => {
    const result = document.getElementById("result").getBoundingClientRect().width;
    return ["plot-q", "plot-u", "plot-v"].map((id) => {
      const svg = document.querySelector(`#${id} svg`);
      const area = svg.querySelector(".plot-area").getBoundingClientRect();
      const legend = svg.querySelector(".legend").getBoundingClientRect();
      return { id, ratio: svg.getBoundingClientRect().width / result, outside: legend.left >= area.right };
    });
  });
  check(widths.every((w) => w.ratio > 0.9), `the plots span the result (${widths.map((w) => w.ratio.toFixed(2))})`);
  check(widths.every((w) => w.outside), "every legend is right of its plot area");
  check(await page.isVisible("#plot-q figcaption"), "the time window shown is explained");
  await page.screenshot({ path: join(shots, "result.png"), fullPage: true });
  await figures("pelican-");

  // 2. A bad value: the message sits by its field; every value is kept, also on reload.
  await page.fill("#q_d", "0.5, abc");
  await page.fill("#settle_within", "2.5");
  await page.click("#run");
  await page.waitForSelector("#q_d-error");
  const byField = await page.evaluate(() => {
    const input = document.getElementById("q_d");
    const error = document.getElementById("q_d-error");
    return input.closest(".field").contains(error) && input.getAttribute("aria-invalid") === "true"
      && input.getAttribute("aria-describedby").includes("q_d-error");
  });
  check(byField, "the error is in the field's box and described by it");
  check((await page.textContent("#q_d-error")).includes("not a number"), "the message says why");
  check((await page.inputValue("#q_d")) === "0.5, abc", "the bad value is kept");
  check((await page.inputValue("#u_max")) === "150, 15", "u_max is kept");
  check((await page.inputValue("#settle_within")) === "2.5", "settle_within is kept");
  await page.screenshot({ path: join(shots, "error.png"), fullPage: true });
  await page.reload();
  check((await page.inputValue("#q_d")) === "0.5, abc", "after a reload the values are still there");
  check((await page.inputValue("#settle_within")) === "2.5", "after a reload settle_within too");

  // 3. Upload a URDF, read its tips, tune it.
  await page.goto(`${base}/`);
  await page.check("input[name=source][value=urdf]");
  await page.setInputFiles("#urdf-file", join(root, "tests", "fixtures", "pelican.urdf"));
  await page.waitForFunction(() => document.getElementById("urdf").value.includes("<robot"));
  await page.click("#read-urdf");
  await page.waitForSelector("select#tip");
  const tips = await page.$$eval("#tip option", (o) => o.map((x) => x.value));
  check(tips.includes("tip"), `the URDF's tips are offered (${tips.join(", ")})`);
  check((await page.textContent(".messages")).includes("2 joints"), "the chain is reported");
  await page.selectOption("#law", "pid_gravity_compensation");
  await page.fill("#q_d", "0.5, 0.4");
  await page.fill("#u_max", "150, 15");
  await page.fill("#settle_within", "");
  await page.click("#run");
  await page.waitForSelector("#verdict");
  check((await page.textContent("#verdict")).includes("Certified"), "the uploaded URDF is certified");
  const urdfRows = await page.$$eval("#gains tbody th", (e) => e.map((x) => x.textContent));
  check(urdfRows.join(",") === "joint1,joint2", `gains by the URDF's joint names (${urdfRows})`);
  check((await page.$$eval("figure svg", (e) => e.length)) >= 3, "the URDF result has its plots");
  await page.screenshot({ path: join(shots, "urdf.png"), fullPage: true });

  // 3b. Issue #27: from the Pelican preset to the Panda's URDF. The preset's target
  // and torque limits are cleared (they are the Pelican's), Read URDF offers every
  // link, takes the 7 arm joints and their effort limits, and the result names the
  // chain and how its tip was chosen.
  await page.goto(`${base}/`);
  await page.evaluate(() => localStorage.clear());
  await page.goto(`${base}/`);
  check((await page.inputValue("#q_d")) === "0.5, 0.4", "the preset's target");
  await page.check("input[name=source][value=urdf]");
  check((await page.inputValue("#q_d")) === "" && (await page.inputValue("#u_max")) === "",
    "switching to a URDF clears the preset's target and torque limits");
  check((await page.textContent("#source-notice")).includes("belong to the preset pelican"), "and says so");
  const panda = readFileSync(join(root, "tests", "fixtures", "urdf_corpus", "example-robot-data", "panda_description", "panda.urdf"), "utf8");
  await page.fill("#urdf", panda);
  await page.click("#read-urdf");
  await page.waitForSelector("select#tip");
  const pandaTips = await page.$$eval("#tip option", (o) => o.map((x) => x.value));
  check(pandaTips.includes("panda_hand") && pandaTips.includes("panda_link4") && pandaTips.includes("panda_leftfinger"),
    `every link a chain can end at is offered (${pandaTips.length})`);
  check((await page.inputValue("#tip")) === "panda_link7", "the chain rule's tip is selected");
  check((await page.textContent("#messages")).includes("7 joints"), "the chain's 7 joints are named");
  check((await page.inputValue("#u_max")) === "87, 87, 87, 87, 12, 12, 12", "the Panda's effort limits");
  await page.selectOption("#bounds_method", "sampled");
  await page.fill("#q0", "0, -0.785, 0, -2.356, 0, 1.571, 0.785");
  await page.fill("#q_d", "0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9");
  await page.click("#run");
  await page.waitForSelector("#verdict");
  const chainText = await page.textContent("#chain");
  check(chainText.includes("panda_link7") && chainText.includes("chain rule") && chainText.includes("panda_joint7"),
    "the result names the chain, its tip and how it was chosen");
  const panels = await page.$$eval("#plot-q svg .legend text", (t) => t.map((x) => x.textContent.trim()));
  check(panels.includes("panda_joint7") && panels.includes("target q_d"), "the legend names the joints and the target's style");
  check(await page.$("#full-run #plot-q-full svg") !== null, "the whole run is on the page");
  await page.screenshot({ path: join(shots, "panda.png"), fullPage: true });
  await figures("");

  // 4. Bestaoui's decentralised PID on the Stanford arm (issue #15).
  await page.goto(`${base}/`);
  await page.check("input[name=source][value=preset]");
  await page.selectOption("#preset", "stanford_arm_3");
  await page.selectOption("#law", "decentralised_pid");
  check(await page.isVisible("#pole"), "the pole field shows for the decentralised law");
  check(!(await page.isVisible("#settle_within")), "the gravity tuner's fields hide");
  await page.fill("#q0", "0, 0, 0.5");
  await page.fill("#q_d", "1, 1, 1");
  await page.fill("#u_max", "");
  await page.fill("#pole", "-30");
  await page.click("#run");
  await page.waitForSelector("#verdict");
  check((await page.textContent("#verdict")).includes("Not certified"), "the decentralised law is never certified");
  check((await page.$$eval("figure svg", (e) => e.length)) >= 3, "the tracking plots are drawn");
  await page.screenshot({ path: join(shots, "decentralised.png"), fullPage: true });
  await figures("decentralised-");

  // 5. Arimoto–Miyazaki's task-space PID on the Pelican (issue #16): the tip target
  // replaces q_d; tune designs the gains and shows the run.
  await page.goto(`${base}/`);
  await page.check("input[name=mode][value=tune]");
  await page.check("input[name=source][value=preset]");
  await page.selectOption("#preset", "pelican");
  await page.selectOption("#law", "task_space_pid");
  check(await page.isVisible("#y_d"), "the tip target shows for the task-space law");
  check(!(await page.isVisible("#q_d")), "the joint target hides for it");
  check(!(await page.isVisible("#disturbance_bias")), "the gravity laws' fields hide");
  await page.fill("#q0", "0.3, 0.5");
  await page.fill("#y_d", "0.3, 0.2");
  await page.fill("#task_axes", "x, y");
  await page.fill("#u_max", "150, 15");
  await page.click("#run");
  await page.waitForSelector("#verdict");
  check((await page.textContent("#verdict")).includes("Not certified"), "the task-space law is never certified");
  const taskRows = await page.$$eval("#gains tbody th", (e) => e.map((x) => x.textContent));
  check(taskRows.includes("task axis x") && taskRows.includes("joint1"), `gains by joint and axis (${taskRows})`);
  check((await page.$$eval("figure svg", (e) => e.length)) >= 4, "the tip, torque, error and W plots are drawn");
  await page.screenshot({ path: join(shots, "task_space.png"), fullPage: true });
  await figures("task_space-");

  // 5b. Issue #27: the token, on a server that needs one. It is typed once and kept
  // in the page's memory between results; it is in no URL, storage or HTML; a reload
  // forgets it.
  const tokenUrl = process.env.GAINTUNE_TOKEN_URL;
  const secret = process.env.GAINTUNE_TEST_TOKEN;
  if (tokenUrl && secret) {
    const tpage = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    tpage.setDefaultTimeout(60_000);
    await tpage.goto(`${tokenUrl}/`);
    await tpage.evaluate(() => localStorage.clear());
    await tpage.goto(`${tokenUrl}/`);
    await tpage.fill("#token", secret);
    await tpage.click("#run");
    await tpage.waitForSelector("#verdict");
    check((await tpage.textContent("#verdict")).includes("Certified"), "with the token, the Pelican is tuned");
    await tpage.fill("#q_d", "0.45, 0.4");
    const [answer] = await Promise.all([
      tpage.waitForResponse((r) => r.request().method() === "POST"),
      tpage.click("#run"),
    ]);
    check(answer.status() === 200, `the second run is accepted (${answer.status()})`);
    check(!answer.request().postData().includes(secret) && answer.request().headers().authorization === `Bearer ${secret}`,
      "the token goes in the Authorization header, not in the form's body");
    await tpage.waitForFunction(() => location.href.includes("q_d=0.45"));
    const second = await tpage.evaluate(() => ({
      verdict: document.getElementById("verdict").textContent,
      tokenError: !!document.getElementById("token-error"),
    }));
    check(second.verdict.includes("Certified") && !second.tokenError, "a second result needs no second typing of the token");
    const leaks = await tpage.evaluate((t) => {
      const stores = [localStorage, sessionStorage].map((s) => Object.keys(s).map((k) => k + "=" + s.getItem(k)).join(";"));
      return {
        url: location.href.includes(t),
        storage: stores.some((x) => x.includes(t)),
        cookie: document.cookie.includes(t),
        html: document.documentElement.outerHTML.includes(t),
      };
    }, secret);
    check(!leaks.url && !leaks.storage && !leaks.cookie && !leaks.html,
      `the token is in no URL, storage, cookie or HTML (${JSON.stringify(leaks)})`);
    await tpage.screenshot({ path: join(shots, "token.png"), fullPage: false });
    await tpage.reload();
    check((await tpage.inputValue("#token")) === "", "a reload forgets the token");
    await tpage.click("#run");
    await tpage.waitForSelector("#token-error");
    check((await tpage.textContent("#token-error")).includes("token"), "without it the server asks for it");
    await tpage.close();
  } else {
    console.log("skip the token (GAINTUNE_TOKEN_URL and GAINTUNE_TEST_TOKEN unset)");
  }

  // 6. A long tune (the Panda's sound bounds on its motion's box, 20 s and more on 2 cores) shows
  // progress and is cancelled. (The UR5's took 1.4 s once the bounds search ended
  // by its box budget, and the job was over before the click.)
  const before = await metric("gaintune_work_cancelled_total");
  await page.goto(`${base}/`);
  await page.check("input[name=source][value=urdf]");
  await page.fill("#urdf", readFileSync(join(root, "tests", "fixtures", "urdf_corpus", "example-robot-data", "panda_description", "panda.urdf"), "utf8"));
  await page.click("#read-urdf");
  await page.waitForSelector("select#tip");
  await page.selectOption("#law", "pid_gravity_compensation");
  await page.selectOption("#bounds_method", "sound");
  await page.fill("#q_d", "0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9");
  await page.fill("#q0", "0, -0.785, 0, -2.356, 0, 1.571, 0.785");
  await page.fill("#u_max", "87, 87, 87, 87, 12, 12, 12");
  await page.click("#run");
  await page.waitForSelector("#progress[data-on='1']");
  await page.waitForTimeout(1500);
  check((await page.textContent("#progress-text")).includes("Working"), "progress is shown");
  await page.click("#cancel");
  await page.waitForFunction(() => document.getElementById("progress-text").textContent.includes("Cancelled"));
  check(true, "the page says it cancelled");
  let freed = false;
  for (let i = 0; i < 50 && !freed; i += 1) {
    freed = (await metric("gaintune_work_cancelled_total")) > before
      && (await metric("gaintune_work_queue_depth")) === 0;
    if (!freed) await new Promise((r) => setTimeout(r, 100));
  }
  check(freed, "the server cancelled the work and freed its slot");
  check((await page.inputValue("#q_d")) === "0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9", "the values stay after cancelling");
  await page.screenshot({ path: join(shots, "cancelled.png"), fullPage: true });
} finally {
  await browser.close();
}
console.log(failures === 0 ? "browser test: all passed" : `browser test: ${failures} failed`);
process.exit(failures === 0 ? 0 : 1);
