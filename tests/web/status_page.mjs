// The status page in headless Chromium (playwright-core) against a running daemon:
//     node status_page.mjs http://127.0.0.1:PORT ARTIFACT_DIR
// Live fps, the preview image, weights and markers arrive; REST changes the calibration step;
// the page fits a phone. Screenshots go to ARTIFACT_DIR. tests/web/run.sh starts the daemon.
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const [base, artifacts] = process.argv.slice(2);
if (!base || !artifacts) {
  console.error('usage: node status_page.mjs BASE_URL ARTIFACT_DIR');
  process.exit(2);
}
mkdirSync(artifacts, { recursive: true });
const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';

class Failure extends Error {}
async function check(what, fn, timeout = 15000) {
  try {
    await fn(timeout);
    console.log(`ok   ${what}`);
  } catch (e) {
    throw new Failure(`${what}: ${e.message.split('\n')[0]}`);
  }
}

// Loads the page and fails on any script error it throws.
async function open(context, errors) {
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(`page error: ${e.message}`));
  page.on('console', (m) => { if (m.type() === 'error') console.log(`     console: ${m.text()}`); });
  await page.goto(base + '/', { waitUntil: 'domcontentloaded' });
  await check('#fps shows a number > 0', (timeout) => page.waitForFunction(
    () => parseFloat(document.getElementById('fps').textContent) > 0, null, { timeout }), 20000);
  return page;
}

let browser;
const errors = [];
try {
  browser = await chromium.launch({ executablePath, headless: true, args: ['--no-sandbox'] });
  const desktop = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  const page = await open(desktop, errors);

  await check('#preview image loaded (naturalWidth > 0)', (timeout) => page.waitForFunction(
    () => document.getElementById('preview').naturalWidth > 0, null, { timeout }));
  await check('#state names a box state', async () => {
    const state = (await page.textContent('#state')).trim();
    if (!['tracking', 'searching', 'calibrating', 'no camera'].includes(state)) throw new Error(`"${state}"`);
  });
  await check('#latency shows p50 / p99', async () => {
    const text = await page.textContent('#latency');
    if (!/^\d+(\.\d+)? \/ \d+(\.\d+)? ms$/.test(text.trim())) throw new Error(`"${text}"`);
  });
  // The timecode ticks with the stream; the clock warning shows exactly when the status says
  // the clock is not synchronised (adjtimex on this machine, whatever it is).
  await check('#timecode shows hh:mm:ss:ff', (timeout) => page.waitForFunction(
    () => /^\d\d:\d\d:\d\d:\d\d$/.test(document.getElementById('timecode').textContent.trim()),
    null, { timeout }));
  await check('#clock-warning follows the clock state', async () => {
    const tc = (await (await page.request.get(new URL('/api/status', base).href)).json()).timecode;
    const shown = await page.isVisible('#clock-warning');
    if (shown !== !tc.clock.synchronised) throw new Error(`shown ${shown}, synchronised ${tc.clock.synchronised}`);
    if (shown && !(await page.textContent('#clock-warning')).includes('not synchronised')) {
      throw new Error(`"${await page.textContent('#clock-warning')}"`);
    }
  });
  await check('#weights has bars', (timeout) => page.waitForFunction(
    () => document.querySelectorAll('#weights li').length > 0, null, { timeout }));
  // The eyes' channels among the weights, and the demo actor blinks (15-20 a minute).
  await check('#weights lists the eye channels', (timeout) => page.waitForFunction(
    () => [...document.querySelectorAll('#weights li .name')].some((n) => n.textContent === 'eyeBlinkLeft'),
    null, { timeout }));
  await check('the demo blinks: eyeBlinkLeft passes 0.5', (timeout) => page.waitForFunction(() => {
    const li = [...document.querySelectorAll('#weights li')]
      .find((x) => x.querySelector('.name').textContent === 'eyeBlinkLeft');
    return li && Number(li.querySelector('.val').textContent) > 0.5;
  }, null, { timeout, polling: 20 }), 20000);
  await check('#markers lists the markers', (timeout) => page.waitForFunction(
    () => document.querySelectorAll('#markers tbody tr').length > 0, null, { timeout }));
  await check('#camera shows camera info', async () => {
    if (!(await page.textContent('#camera')).includes('camera')) throw new Error('empty');
  });
  // The stream draws the plot from the WebSocket: its header counter shows messages a second.
  await check('WebSocket /api/stream delivers frames', (timeout) => page.waitForFunction(
    () => /stream: [1-9]\d*\/s/.test(document.getElementById('link').textContent), null, { timeout }));

  if ((await page.textContent('#cal-step')).trim() === 'not calibrating') {
    await page.click('#btn-pose');  // refused (409) before REST: the page shows why
    await check('POSE before REST shows the 409 error text', (timeout) => page.waitForFunction(
      () => /REST/.test(document.getElementById('cal-error').textContent) &&
            !document.getElementById('cal-error').hidden, null, { timeout }), 5000);
  }
  const before = (await page.textContent('#cal-step')).trim();
  await page.click('#btn-rest');
  await check(`#btn-rest changes #cal-step (was "${before}")`, (timeout) => page.waitForFunction(
    (b) => document.getElementById('cal-step').textContent.trim() !== b, before, { timeout }));
  console.log(`     #cal-step now "${(await page.textContent('#cal-step')).trim()}"`);
  await check('no error shown after REST', async () => {
    const err = page.locator('#cal-error');
    if (await err.isVisible()) throw new Error(await err.textContent());
  });
  await page.waitForTimeout(1500);  // let the plot fill a little for the screenshot
  await page.screenshot({ path: join(artifacts, 'status_page.png'), fullPage: true });
  console.log(`     screenshot ${join(artifacts, 'status_page.png')}`);

  const phone = await browser.newContext({ viewport: { width: 390, height: 844 }, deviceScaleFactor: 2,
                                           isMobile: true, hasTouch: true });
  const small = await open(phone, errors);
  await small.waitForTimeout(1500);
  await check('the page fits a 390 px wide phone (no sideways scrolling)', async () => {
    const width = await small.evaluate(() => document.documentElement.scrollWidth);
    if (width > 390) throw new Error(`page is ${width} px wide`);
  });
  await small.screenshot({ path: join(artifacts, 'status_page_phone.png') });
  await small.screenshot({ path: join(artifacts, 'status_page_phone_full.png'), fullPage: true });
  console.log(`     screenshots ${join(artifacts, 'status_page_phone.png')}, status_page_phone_full.png`);

  if (errors.length) throw new Failure(errors.join('; '));
  console.log('web_status_page: PASS');
} catch (e) {
  console.error(`web_status_page: FAIL: ${e instanceof Failure ? e.message : e.stack || e}`);
  process.exitCode = 1;
} finally {
  if (browser) await browser.close();
}
