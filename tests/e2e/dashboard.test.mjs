// Browser test of the robotd dashboard: starts robotd (simulation) on a free loopback port with a
// known token, drives Debian's chromium with playwright-core, and checks the page end to end.
//
//   ROBOTD_BIN=/path/to/robotd node --test      (default: ../../build/server/daemon/robotd)
//   CHROMIUM_BIN=/usr/bin/chromium               (default)

import { after, before, describe, it } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdirSync, existsSync } from 'node:fs';
import net from 'node:net';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const ROBOTD = process.env.ROBOTD_BIN || path.resolve(here, '../../build/server/daemon/robotd');
const CHROMIUM = process.env.CHROMIUM_BIN || '/usr/bin/chromium';
const TOKEN = 'e2e-test-token-0123456789abcdef';
const ARTIFACTS = path.join(here, 'artifacts');

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function freePort() {
  return new Promise((resolve, reject) => {
    const srv = net.createServer();
    srv.unref();
    srv.on('error', reject);
    srv.listen(0, '127.0.0.1', () => {
      const { port } = srv.address();
      srv.close(() => resolve(port));
    });
  });
}

// Polls fn until it returns a truthy value; throws with the last value after timeoutMs.
async function waitFor(what, fn, timeoutMs = 10000, everyMs = 100) {
  const deadline = Date.now() + timeoutMs;
  let last;
  for (;;) {
    try { last = await fn(); } catch (e) { last = e; }
    if (last && !(last instanceof Error)) return last;
    if (Date.now() > deadline) throw new Error(`timed out waiting for ${what} (last: ${last})`);
    await sleep(everyMs);
  }
}

let robotd = null;
let robotdLog = '';
let browser = null;
let page = null;
let base = '';

async function api(method, route, { auth = false } = {}) {
  const headers = auth ? { Authorization: `Bearer ${TOKEN}` } : {};
  const res = await fetch(`${base}/api/v1${route}`, { method, headers });
  return { status: res.status, json: await res.json().catch(() => null) };
}
const getState = async () => (await api('GET', '/state')).json;
const stats = () => page.evaluate(() => window.__dashboard.stats());
const dist = (a, b) => Math.hypot(a.x - b.x, a.y - b.y);

function killRobotd() {
  if (robotd && robotd.exitCode === null && robotd.signalCode === null) {
    robotd.kill('SIGTERM');
    const p = robotd;
    setTimeout(() => { if (p.exitCode === null && p.signalCode === null) p.kill('SIGKILL'); }, 3000).unref();
  }
}
process.on('exit', () => { if (robotd && robotd.exitCode === null) robotd.kill('SIGKILL'); });

describe('dashboard', () => {
  before(async () => {
    assert.ok(existsSync(ROBOTD), `robotd not found at ${ROBOTD} (set ROBOTD_BIN)`);
    assert.ok(existsSync(CHROMIUM), `chromium not found at ${CHROMIUM} (apt-get install chromium)`);
    mkdirSync(ARTIFACTS, { recursive: true });

    const port = await freePort();
    base = `http://127.0.0.1:${port}`;
    robotd = spawn(ROBOTD, ['--listen', `127.0.0.1:${port}`, '--token', TOKEN],
      { stdio: ['ignore', 'pipe', 'pipe'] });
    const keep = (d) => { robotdLog = (robotdLog + d).slice(-20000); };
    robotd.stdout.on('data', keep);
    robotd.stderr.on('data', keep);
    await waitFor('robotd /health', async () => (await fetch(`${base}/api/v1/health`)).ok, 15000)
      .catch((e) => { throw new Error(`${e.message}\nrobotd log:\n${robotdLog}`); });

    // playwright-core's launch() gives the browser a fresh temporary --user-data-dir of its own.
    browser = await chromium.launch({
      executablePath: CHROMIUM,
      headless: true,
      args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
        '--disable-background-networking', '--disable-component-update', '--disable-sync'],
    });
    page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    page.on('pageerror', (e) => console.error('page error:', e.message));
    await page.goto(`${base}/#token=${TOKEN}`);
  });

  after(async () => {
    try {
      if (page) await page.screenshot({ path: path.join(ARTIFACTS, 'dashboard.png') });
    } catch (e) {
      console.error('screenshot failed:', e.message);
    }
    try { await browser?.close(); } catch { /* already gone */ }
    killRobotd();
  });

  it('loads and shows connected', async () => {
    await page.waitForSelector('#map');
    await waitFor('connected and authenticated', async () => {
      const s = await stats();
      return s.connection === 'connected' && s.authed;
    });
    assert.match(await page.textContent('#conn'), /^connected/);
    assert.equal(await page.evaluate(() => localStorage.getItem('robotd.token')), TOKEN);
  });

  it('the trajectory grows', async () => {
    const n0 = (await waitFor('trajectory points', async () => (await stats()).estimated > 0)) && (await stats()).estimated;
    await waitFor('more trajectory points', async () => (await stats()).estimated > n0 + 5, 10000);
    const s = await stats();
    assert.ok(s.ground_truth > 0, 'ground-truth trajectory present in simulation');
    assert.ok(Number(await page.getAttribute('body', 'data-est-points')) > n0);
  });

  it('a loop event re-reads the corrected trajectory, marks it and counts', async () => {
    // The simulated default runs the odometry (no loop closure), so the event is handed to the
    // page as the WebSocket would deliver it; the daemon side is tests/server/daemon.
    const s0 = await stats();
    assert.equal(s0.estimatedRevision, 0, 'GET /trajectory carries revision 0 before any correction');
    const { json } = await api('GET', '/trajectory?kind=estimated');
    const t = json.points[json.points.length - 1].t;
    await page.evaluate((ev) => window.__dashboard.handleMessage(ev), {
      type: 'loop', seq: 1, kind: 'loop', t, match_t: json.points[0].t, inliers: 64,
      shift_m: 0.123, yaw_change_rad: 0.05, trajectory_revision: 0,
    });
    await waitFor('the estimated trajectory re-read', async () => {
      const s = await stats();
      return s.estimatedLoads > s0.estimatedLoads && s.estimatedRevision === 0 && s.estimated > 0;
    });
    assert.equal((await stats()).loopMarks, 1);
    assert.match(await page.textContent('#message'), /^loop closed: pose corrected by 0\.12 m/);
    // The counters come from /metrics (robotd_slam_loop_corrections_total): none here.
    await waitFor('loop counters shown', async () => /^0 loops · 0 relocalized$/.test(await page.textContent('#loops')));
    assert.deepEqual((await stats()).loops, { loop: 0, relocalization: 0, map_localized: 0 });

    // A trajectory increment of another revision than the points held is a rewrite: re-read.
    const s1 = await stats();
    await page.evaluate(() => window.__dashboard.handleMessage(
      { type: 'trajectory', kind: 'estimated', points: [], last_seq: 0, truncated: false, revision: 7 }));
    await waitFor('re-read on a new revision', async () => (await stats()).estimatedLoads > s1.estimatedLoads);
  });

  it('holding W moves the simulated robot', async () => {
    const before = (await getState()).ground_truth;
    await page.keyboard.down('w');
    await sleep(1500);
    await page.keyboard.up('w');
    // The simulated world may run behind the wall clock on a loaded machine (it renders the
    // camera for the navigator): give the motion a few seconds to show in the ground truth.
    let moved = 0;
    await waitFor('ground truth moved', async () => {
      moved = dist(before, (await getState()).ground_truth);
      return moved > 0.1;
    }, 6000).catch(() => {});
    assert.ok(moved > 0.1, `ground truth moved ${moved.toFixed(3)} m`);
  });

  it('the map shows the navigator\'s occupancy grid', async () => {
    const s = await waitFor('a map on the page', async () => {
      const st = await stats();
      return st.mapVersion > 0 && st.mapCells > 0 ? st : null;
    }, 15000);
    const { status, json } = await api('GET', '/map');
    assert.equal(status, 200);
    assert.equal(json.grid.encoding, 'base64-int8');
    assert.ok(json.version >= s.mapVersion, `GET /map version ${json.version} behind the page's ${s.mapVersion}`);
    assert.match(await page.textContent('#mapinfo'), /^map v\d+/);
  });

  it('clicking the map sends an accepted goal', async () => {
    const box = await page.locator('#map').boundingBox();
    // ~1.2 m straight ahead of the robot (the view follows it; it faces +x at the start): floor
    // the camera has seen free, so the navigator takes the goal (it refuses goals in obstacles)
    await page.mouse.click(box.x + box.width / 2 + 72, box.y + box.height / 2);
    const s = await waitFor('goal on the page', async () => {
      const st = await stats();
      // the WebSocket's goal event may show the goal before the POST's reply has come back
      return st.goal?.id && st.goalHttpStatus ? st : null;
    });
    assert.equal(s.goalHttpStatus, 202);
    const { status, json } = await api('GET', `/goals/${s.goal.id}`);
    assert.equal(status, 200);
    assert.equal(json.id, s.goal.id);
    assert.ok(['accepted', 'active', 'succeeded', 'aborted'].includes(json.status), json.status);
    assert.match(await page.textContent('#goal'), new RegExp(s.goal.id));
  });

  it('E-STOP latches and stops the robot', async () => {
    await page.click('#estop');
    await waitFor('estop true in /state', async () => (await getState()).estop === true, 5000);
    await waitFor('estop shown on the page', async () => (await stats()).estop === true, 5000);
    await sleep(1000);
    const a = await getState();
    await sleep(500);
    const b = await getState();
    assert.equal(b.estop, true);
    assert.equal(b.command_source, 'estop');
    assert.ok(Math.abs(b.velocity.linear_mps) < 0.02, `linear ${b.velocity.linear_mps}`);
    const drift = dist(a.ground_truth, b.ground_truth);
    assert.ok(drift < 0.02, `robot still moving: ${drift.toFixed(3)} m in 0.5 s`);
  });
});
