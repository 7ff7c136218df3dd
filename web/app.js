// robotd dashboard: map, trajectories, goals, teleop, slip plot, e-stop.
// Plain ES module, no build step. Talks to /api/v1 (REST) and /api/v1/stream (WebSocket).

const API = '/api/v1';
const MAX_LINEAR = 0.5;    // m/s sent at full stick / key (the server clamps to its limits)
const MAX_ANGULAR = 1.2;   // rad/s
const TELEOP_PERIOD_MS = 100;
const SLIP_WINDOW_S = 60;

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------- token

const token = {
  get() { return localStorage.getItem('robotd.token') || ''; },
  set(value) { localStorage.setItem('robotd.token', value); },
};

function tokenFromFragment() {
  const m = /(?:^|[#&])token=([^&]*)/.exec(location.hash);
  if (!m) return;
  token.set(decodeURIComponent(m[1]));
  history.replaceState(null, '', location.pathname + location.search);
}

// ---------------------------------------------------------------- messages

let messageTimer = 0;
function say(text) {
  $('message').textContent = text;
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { $('message').textContent = ''; }, 6000);
}

async function rest(method, path, body, auth = true) {
  const headers = {};
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  if (auth && token.get()) headers.Authorization = `Bearer ${token.get()}`;
  const res = await fetch(API + path, {
    method, headers, body: body === undefined ? undefined : JSON.stringify(body),
  });
  let json = null;
  try { json = await res.json(); } catch { /* empty body */ }
  if (!res.ok) {
    const msg = json?.error ? `${json.error.code}: ${json.error.message}` : `HTTP ${res.status}`;
    throw Object.assign(new Error(msg), { status: res.status });
  }
  return { status: res.status, json };
}

// ---------------------------------------------------------------- series

// An append-only series read from REST once (since=0), then kept up to date by WebSocket
// increments. Increments that arrive while the REST read runs are buffered; a gap (an increment
// starting past last seq + 1) triggers a REST read from the last seq. A series the server
// rewrote (the estimated trajectory after a loop closure: a new `revision`) is read again whole.
class Series {
  constructor(path) {
    this.path = path;
    this.points = [];
    this.lastSeq = 0;
    this.revision = null;  // the server's revision of the points held (null: unknown yet)
    this.loading = false;
    this.pending = [];
    this.restart = false;
    this.loads = 0;        // whole reads started (tests)
  }

  reset() { this.points = []; this.lastSeq = 0; this.pending = []; this.revision = null; this.loads++; }

  append(points) {
    for (const p of points) {
      if (p.seq > this.lastSeq) { this.points.push(p); this.lastSeq = p.seq; }
    }
  }

  ingest(points, revision) {
    if (revision !== undefined && this.revision !== null && revision !== this.revision) {
      if (this.loading) this.restart = true; else this.reload();
      return;
    }
    if (!points.length) return;
    if (this.loading) { this.pending.push(...points); return; }
    if (points[0].seq > this.lastSeq + 1) { this.pending.push(...points); this.load(); return; }
    this.append(points);
  }

  // Re-reads the whole series (after a reconnect: the server may have restarted, and its seqs
  // with it).
  reload() {
    this.restart = true;
    this.load();
  }

  async load() {
    if (this.loading) return;
    this.loading = true;
    try {
      for (;;) {
        if (this.restart) { this.restart = false; this.reset(); }
        const sep = this.path.includes('?') ? '&' : '?';
        const { json } = await rest('GET', `${this.path}${sep}since=${this.lastSeq}`, undefined, false);
        if (this.restart) continue;
        if (json.truncated) { this.restart = true; continue; }
        // Rewritten while we read (a loop closure between two pages): start again.
        if (json.revision !== undefined) {
          if (this.revision !== null && json.revision !== this.revision) { this.restart = true; continue; }
          this.revision = json.revision;
        }
        this.append(json.points);
        if (!json.more) break;
      }
    } catch (e) {
      say(`reading ${this.path}: ${e.message}`);
    } finally {
      this.loading = false;
      const pending = this.pending;
      this.pending = [];
      this.append(pending);
    }
  }
}

const series = {
  estimated: new Series('/trajectory?kind=estimated'),
  ground_truth: new Series('/trajectory?kind=ground_truth'),
  slip: new Series('/slip'),
};

// ---------------------------------------------------------------- state

const model = {
  connection: 'connecting',
  authed: false,
  state: null,
  goal: null,          // last goal we know of: {id, x, y, yaw, status, reason}
  goalHttpStatus: 0,
  map: null,           // the navigator's map: {version, grid, path, obstacles, image}
  loops: { loop: 0, relocalization: 0, map_localized: 0 },  // from /metrics
  loopMarks: [],       // loop events seen by this page: {kind, t}, drawn on the trajectory
};

function setConnection(status, text = status) {
  model.connection = status;
  document.body.dataset.connection = status;
  const badge = $('conn');
  badge.textContent = text;
  badge.className = `badge badge-${status}`;
}

function fmt(n, digits = 2) { return Number.isFinite(n) ? n.toFixed(digits) : '–'; }

const MODES = ['idle', 'charging', 'moving', 'paused', 'waiting', 'emergency', 'going home',
  'docking', 'adapter error'];

function renderState() {
  const s = model.state;
  if (!s) return;
  const tracking = $('tracking');
  tracking.textContent = s.tracking;
  tracking.className = s.tracking === 'tracking' ? 'ok' : s.tracking === 'lost' ? 'bad' : 'warn';
  const es = $('estop-state');
  es.textContent = s.estop ? 'LATCHED' : 'off';
  es.className = s.estop ? 'bad' : 'ok';
  $('estop').classList.toggle('latched', s.estop);
  $('source').textContent = s.command_source;
  $('mode').textContent = `${s.mode} ${MODES[s.mode] ?? ''}`;
  $('pose').textContent = `${fmt(s.pose.x)}, ${fmt(s.pose.y)} m  ${fmt(s.pose.yaw * 180 / Math.PI, 0)}°`;
  $('velocity').textContent = `${fmt(s.velocity.linear_mps)} m/s  ${fmt(s.velocity.angular_radps)} rad/s`;
  $('map-name').textContent = s.map_name ? `map: ${s.map_name}` : '';
  const drives = $('drives');
  drives.replaceChildren(...s.drives.map((d) => {
    const li = document.createElement('li');
    const name = document.createElement('span');
    name.textContent = d.name;
    const st = document.createElement('span');
    st.textContent = d.fault ? `${d.state} (${d.fault})` : d.state;
    st.className = d.fault ? 'bad' : d.state.replace('_', ' ') === 'operation enabled' ? 'ok' : 'warn';
    li.append(name, st);
    return li;
  }));
  if (s.goal && (!model.goal || model.goal.id === s.goal.id)) {
    model.goal = { ...(model.goal ?? {}), ...s.goal };
  }
  renderGoal();
}

function renderGoal() {
  const g = model.goal;
  const el = $('goal');
  if (!g) { el.textContent = 'none — click the map'; el.className = 'goal muted'; return; }
  const cls = { accepted: 'ok', active: 'ok', succeeded: 'ok', aborted: 'bad', canceled: 'warn' };
  el.className = `goal ${cls[g.status] ?? ''}`;
  let text = `${g.id} ${g.status}`;
  if (Number.isFinite(g.x)) text += ` → (${fmt(g.x)}, ${fmt(g.y)})`;
  if (Number.isFinite(g.distance_remaining_m)) text += `, ${fmt(g.distance_remaining_m)} m left`;
  if (Number.isFinite(g.eta_s)) text += ` (ETA ${fmt(g.eta_s)} s)`;
  if (g.reason) text += ` — ${g.reason}`;
  el.textContent = text;
}

function renderLoops() {
  const l = model.loops;
  let text = `${l.loop} loop${l.loop === 1 ? '' : 's'} · ${l.relocalization} relocalized`;
  if (l.map_localized) text += ` · in saved map`;
  $('loops').textContent = text;
}

// A loop closure (or relocalization) corrected the estimated trajectory: read it again, mark
// the place, refresh the counters.
function onLoop(msg) {
  model.loopMarks.push({ kind: msg.kind, t: msg.t });
  if (model.loopMarks.length > 200) model.loopMarks.shift();
  series.estimated.reload();
  const what = { loop: 'loop closed', relocalization: 'relocalized', map_localized: 'localized in the saved map' };
  const cues = { depth: ' (by the depth\'s shape)', floor: ' (by the floor\'s texture)' };
  const by = cues[msg.cue] ?? '';
  say(`${what[msg.kind] ?? msg.kind}${by}: pose corrected by ${fmt(msg.shift_m)} m, ${fmt(msg.yaw_change_rad * 180 / Math.PI, 1)}°`);
  pollMetrics();
}

function renderCounts() {
  const n = `${series.estimated.points.length} est · ${series.ground_truth.points.length} gt`;
  $('points').textContent = n;
  document.body.dataset.estPoints = series.estimated.points.length;
}

// ---------------------------------------------------------------- WebSocket

let ws = null;
let backoffMs = 500;

function handleMessage(msg) {
  switch (msg.type) {
    case 'auth_ok': model.authed = true; break;
    case 'state': model.state = msg.data; renderState(); break;
    case 'trajectory': series[msg.kind]?.ingest(msg.points, msg.revision); break;
    case 'slip': series.slip.ingest(msg.points); break;
    case 'map': setMap(msg.data); break;
    case 'slip_event': say(`slip ${msg.state} (φ ${fmt(msg.factor)})`); break;
    case 'loop': onLoop(msg); break;
    case 'goal':
      if (!model.goal || model.goal.id === msg.goal.id || msg.goal.status === 'accepted') {
        model.goal = { ...msg.goal };
        renderGoal();
      }
      break;
    case 'error':
      if (msg.error.code === 'unauthorized') {
        setConnection('connected', 'connected (bad token)');
      }
      say(`${msg.error.code}: ${msg.error.message}`);
      break;
    default: break;
  }
}

function connect() {
  setConnection('connecting');
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}${API}/stream`;
  const sock = new WebSocket(url);
  ws = sock;
  model.authed = false;

  sock.onopen = () => {
    backoffMs = 500;
    if (token.get()) sock.send(JSON.stringify({ type: 'auth', token: token.get() }));
    sock.send(JSON.stringify({ type: 'subscribe', channels: ['state', 'trajectory', 'slip', 'events', 'map'] }));
    setConnection('connected', token.get() ? 'connected' : 'connected (read-only)');
    for (const s of Object.values(series)) s.reload();
  };

  sock.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    handleMessage(msg);
  };

  sock.onclose = () => {
    if (ws !== sock) return;
    ws = null;
    model.authed = false;
    const wait = backoffMs;
    backoffMs = Math.min(backoffMs * 2, 8000);
    setConnection('disconnected', `disconnected — retry in ${(wait / 1000).toFixed(1)} s`);
    setTimeout(connect, wait);
  };
  sock.onerror = () => { /* onclose follows */ };
}

function wsSend(obj) {
  if (ws && ws.readyState === WebSocket.OPEN) { ws.send(JSON.stringify(obj)); return true; }
  return false;
}

// ---------------------------------------------------------------- map view

const map = $('map');
const view = { cx: 0, cy: 0, scale: 60, follow: true, centered: false }; // scale: px per metre

function resizeCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * dpr);
  const h = Math.round(canvas.clientHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return dpr;
}

function toScreen(x, y) {
  return [map.clientWidth / 2 + (x - view.cx) * view.scale,
    map.clientHeight / 2 - (y - view.cy) * view.scale];
}
function toWorld(px, py) {
  return [view.cx + (px - map.clientWidth / 2) / view.scale,
    view.cy - (py - map.clientHeight / 2) / view.scale];
}

// The occupancy grid (api/openapi.yaml, Map): base64 signed bytes, -1 unknown, 0..100 occupied,
// row iy from the map's origin upwards. Drawn once into an offscreen canvas, one pixel a cell.
function setMap(m) {
  if (!m?.grid || m.grid.encoding !== 'base64-int8') return;
  const { width, height } = m.grid;
  const bytes = Uint8Array.from(atob(m.grid.cells), (ch) => ch.charCodeAt(0));
  if (width <= 0 || height <= 0 || bytes.length !== width * height) return;
  const img = new ImageData(width, height);
  for (let iy = 0; iy < height; iy++) {
    for (let ix = 0; ix < width; ix++) {
      const v = (bytes[iy * width + ix] << 24) >> 24; // int8
      const o = ((height - 1 - iy) * width + ix) * 4;  // canvas rows go down, map rows up
      if (v < 0) continue;                              // unknown: transparent
      const occ = v / 100;
      img.data[o] = 40 + 200 * occ; img.data[o + 1] = 52 - 20 * occ; img.data[o + 2] = 64 - 30 * occ;
      img.data[o + 3] = 90 + 150 * occ;
    }
  }
  const canvas = document.createElement('canvas');
  canvas.width = width; canvas.height = height;
  canvas.getContext('2d').putImageData(img, 0, 0);
  model.map = { ...m, image: canvas };
  $('mapinfo') && ($('mapinfo').textContent = `map v${m.version}, ${width}×${height} cells`);
}

function drawOccupancy(ctx) {
  const m = model.map;
  if (!m) return;
  const g = m.grid;
  const [sx, sy] = toScreen(g.origin_x_m, g.origin_y_m + g.height * g.resolution_m);
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(m.image, sx, sy, g.width * g.resolution_m * view.scale, g.height * g.resolution_m * view.scale);
  if (m.path?.length > 1) {
    ctx.strokeStyle = '#f0c05a'; ctx.lineWidth = 1.5; ctx.setLineDash([3, 3]);
    ctx.beginPath();
    m.path.forEach(([x, y], i) => { const [px, py] = toScreen(x, y); if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py); });
    ctx.stroke(); ctx.setLineDash([]);
  }
  for (const o of m.obstacles ?? []) {
    const [px, py] = toScreen(o.x, o.y);
    ctx.strokeStyle = o.moving ? '#ff6b6b' : '#a0a8b0';
    ctx.beginPath(); ctx.arc(px, py, Math.max(3, o.radius_m * view.scale), 0, 2 * Math.PI); ctx.stroke();
    if (o.moving) { ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(px + o.vx * view.scale, py - o.vy * view.scale); ctx.stroke(); }
  }
}

function drawGrid(ctx) {
  const w = map.clientWidth;
  const h = map.clientHeight;
  const [x0, y1] = toWorld(0, 0);
  const [x1, y0] = toWorld(w, h);
  const step = view.scale > 30 ? 1 : view.scale > 6 ? 5 : 25;
  ctx.lineWidth = 1;
  for (let x = Math.floor(x0 / step) * step; x <= x1; x += step) {
    const [sx] = toScreen(x, 0);
    ctx.strokeStyle = x === 0 ? '#3b4a58' : '#1f272f';
    ctx.beginPath(); ctx.moveTo(sx, 0); ctx.lineTo(sx, h); ctx.stroke();
  }
  for (let y = Math.floor(y0 / step) * step; y <= y1; y += step) {
    const [, sy] = toScreen(0, y);
    ctx.strokeStyle = y === 0 ? '#3b4a58' : '#1f272f';
    ctx.beginPath(); ctx.moveTo(0, sy); ctx.lineTo(w, sy); ctx.stroke();
  }
  ctx.fillStyle = '#5d6873';
  ctx.font = '11px system-ui';
  ctx.fillText(`grid ${step} m`, w - 64, 20);
}

function drawPath(ctx, points, color, dash) {
  if (points.length < 2) return;
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.setLineDash(dash);
  ctx.beginPath();
  const stride = Math.max(1, Math.floor(points.length / 5000));
  for (let i = 0; i < points.length; i += stride) {
    const [sx, sy] = toScreen(points[i].x, points[i].y);
    if (i === 0) ctx.moveTo(sx, sy); else ctx.lineTo(sx, sy);
  }
  const last = points[points.length - 1];
  ctx.lineTo(...toScreen(last.x, last.y));
  ctx.stroke();
  ctx.setLineDash([]);
}

// Where the loops seen by this page closed: a ring on the estimated trajectory at the event's
// stamp (found again after each re-read, so it stays on the corrected path).
function drawLoopMarks(ctx, points) {
  if (!points.length) return;
  for (const m of model.loopMarks) {
    let lo = 0;
    let hi = points.length - 1;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (points[mid].t < m.t) lo = mid + 1; else hi = mid; }
    const [sx, sy] = toScreen(points[lo].x, points[lo].y);
    ctx.strokeStyle = m.kind === 'loop' ? '#c77dff' : '#f2b84b';
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(sx, sy, 6, 0, 2 * Math.PI); ctx.stroke();
  }
}

function drawRobot(ctx, pose, fill, stroke) {
  const [sx, sy] = toScreen(pose.x, pose.y);
  const r = Math.max(8, 0.25 * view.scale);
  ctx.save();
  ctx.translate(sx, sy);
  ctx.rotate(-pose.yaw);
  ctx.fillStyle = fill;
  ctx.strokeStyle = stroke;
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(r * 1.4, 0);
  ctx.lineTo(-r, r * 0.9);
  ctx.lineTo(-r * 0.5, 0);
  ctx.lineTo(-r, -r * 0.9);
  ctx.closePath();
  ctx.fill();
  ctx.stroke();
  ctx.restore();
}

function drawGoal(ctx, g) {
  if (!g || !Number.isFinite(g.x)) return;
  const [sx, sy] = toScreen(g.x, g.y);
  const colors = { accepted: '#f2b84b', active: '#f2b84b', succeeded: '#5fd38d', aborted: '#e5484d', canceled: '#7d8894' };
  const c = colors[g.status] ?? '#f2b84b';
  ctx.strokeStyle = c;
  ctx.fillStyle = c;
  ctx.lineWidth = 2;
  ctx.beginPath(); ctx.arc(sx, sy, 10, 0, 2 * Math.PI); ctx.stroke();
  ctx.beginPath(); ctx.arc(sx, sy, 3, 0, 2 * Math.PI); ctx.fill();
  if (Number.isFinite(g.yaw)) {
    ctx.beginPath(); ctx.moveTo(sx, sy);
    ctx.lineTo(sx + 22 * Math.cos(g.yaw), sy - 22 * Math.sin(g.yaw)); ctx.stroke();
  }
  ctx.font = '12px system-ui';
  ctx.fillText(`${g.id ?? ''} ${g.status ?? ''}`, sx + 14, sy - 12);
}

function drawMap() {
  const dpr = resizeCanvas(map);
  const ctx = map.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = '#0c1014';
  ctx.fillRect(0, 0, map.clientWidth, map.clientHeight);

  const s = model.state;
  if (s && view.follow && !(drag && !drag.aim)) { view.cx = s.pose.x; view.cy = s.pose.y; }
  else if (s && !view.centered) { view.cx = s.pose.x; view.cy = s.pose.y; }
  if (s) view.centered = true;

  drawOccupancy(ctx);
  drawGrid(ctx);
  drawPath(ctx, series.ground_truth.points, '#5fd38d', [6, 4]);
  drawPath(ctx, series.estimated.points, '#4fb3ff', []);
  drawLoopMarks(ctx, series.estimated.points);
  drawGoal(ctx, model.goal);
  if (drag?.aim && drag.to) {
    const [x, y] = drag.from;
    drawGoal(ctx, { x, y, yaw: Math.atan2(drag.to[1] - y, drag.to[0] - x), id: 'new', status: 'heading' });
  }
  if (s?.ground_truth) drawRobot(ctx, s.ground_truth, 'rgba(95, 211, 141, 0.25)', '#5fd38d');
  if (s) drawRobot(ctx, s.pose, 'rgba(79, 179, 255, 0.85)', '#cfe9ff');
}

// Pan (drag), zoom (wheel), click = goal (heading: towards it from the robot),
// shift + drag = goal at the press point with the drag's direction as heading.
let drag = null;
function eventWorld(e) {
  const rect = map.getBoundingClientRect();
  return toWorld(e.clientX - rect.left, e.clientY - rect.top);
}
map.addEventListener('pointerdown', (e) => {
  drag = { x: e.clientX, y: e.clientY, cx: view.cx, cy: view.cy, moved: false, aim: e.shiftKey };
  if (drag.aim) drag.from = eventWorld(e);
  map.setPointerCapture(e.pointerId);
});
map.addEventListener('pointermove', (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x;
  const dy = e.clientY - drag.y;
  if (Math.hypot(dx, dy) > 4) drag.moved = true;
  if (drag.aim) { drag.to = eventWorld(e); return; }
  if (drag.moved) {
    view.follow = false;
    $('follow').checked = false;
    view.cx = drag.cx - dx / view.scale;
    view.cy = drag.cy + dy / view.scale;
  }
});
map.addEventListener('pointerup', (e) => {
  const d = drag;
  drag = null;
  if (!d) return;
  if (d.aim) {
    const [x, y] = d.from;
    const [tx, ty] = eventWorld(e);
    sendGoal(x, y, d.moved ? Math.atan2(ty - y, tx - x) : undefined);
  } else if (!d.moved) {
    const [x, y] = eventWorld(e);
    sendGoal(x, y);
  }
});
map.addEventListener('pointercancel', () => { drag = null; });
map.addEventListener('wheel', (e) => {
  e.preventDefault();
  const rect = map.getBoundingClientRect();
  const px = e.clientX - rect.left;
  const py = e.clientY - rect.top;
  const [wx, wy] = toWorld(px, py);
  view.scale = Math.min(400, Math.max(2, view.scale * Math.exp(-e.deltaY * 0.0015)));
  if (!view.follow) {
    // keep the point under the cursor fixed
    const [nx, ny] = toWorld(px, py);
    view.cx += wx - nx;
    view.cy += wy - ny;
  }
}, { passive: false });

$('center').addEventListener('click', () => {
  if (model.state) { view.cx = model.state.pose.x; view.cy = model.state.pose.y; }
});
$('follow').addEventListener('change', (e) => { view.follow = e.target.checked; });

async function sendGoal(x, y, heading) {
  // Default heading: the direction from the robot to the goal.
  const p = model.state?.pose ?? { x: 0, y: 0 };
  const yaw = heading ?? Math.atan2(y - p.y, x - p.x);
  const body = { x: +x.toFixed(3), y: +y.toFixed(3), yaw: +yaw.toFixed(3) };
  try {
    const { status, json } = await rest('POST', '/goals', body);
    model.goalHttpStatus = status;
    model.goal = { ...json };
    renderGoal();
  } catch (e) {
    model.goalHttpStatus = e.status ?? 0;
    say(`goal: ${e.message}`);
  }
}

// ---------------------------------------------------------------- slip plot

function drawSlip() {
  const canvas = $('slip');
  const dpr = resizeCanvas(canvas);
  const ctx = canvas.getContext('2d');
  const w = canvas.clientWidth;
  const h = canvas.clientHeight;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = '#0c1014';
  ctx.fillRect(0, 0, w, h);

  const pts = series.slip.points;
  const tEnd = pts.length ? pts[pts.length - 1].t : 0;
  const tStart = tEnd - SLIP_WINDOW_S;
  let first = pts.length;
  while (first > 0 && pts[first - 1].t >= tStart) first--;
  const shown = pts.slice(first);
  let yMax = 1.2;
  for (const p of shown) yMax = Math.max(yMax, p.factor * 1.1);
  const pad = 4;
  const X = (t) => pad + ((t - tStart) / SLIP_WINDOW_S) * (w - 2 * pad);
  const Y = (v) => h - pad - (v / yMax) * (h - 2 * pad);

  ctx.strokeStyle = '#2a333c';
  ctx.lineWidth = 1;
  for (const v of [0, 0.5, 1]) {
    ctx.beginPath(); ctx.moveTo(0, Y(v)); ctx.lineTo(w, Y(v)); ctx.stroke();
  }
  ctx.fillStyle = '#5d6873';
  ctx.font = '10px system-ui';
  ctx.fillText('1.0', 2, Y(1) - 2);
  ctx.fillText(`${SLIP_WINDOW_S} s`, w - 28, h - 6);

  if (!shown.length) {
    ctx.fillText('no slip data yet', w / 2 - 36, h / 2);
    return;
  }
  ctx.strokeStyle = '#f2b84b';
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  shown.forEach((p, i) => (i ? ctx.lineTo(X(p.t), Y(p.factor)) : ctx.moveTo(X(p.t), Y(p.factor))));
  ctx.stroke();
  ctx.fillStyle = '#e5484d';
  for (const p of shown) {
    if (p.slipping) { ctx.beginPath(); ctx.arc(X(p.t), Y(p.factor), 2.5, 0, 2 * Math.PI); ctx.fill(); }
  }
}

// ---------------------------------------------------------------- teleop

const keys = new Set();
const KEYMAP = {
  KeyW: 'fwd', ArrowUp: 'fwd', KeyS: 'back', ArrowDown: 'back',
  KeyA: 'left', ArrowLeft: 'left', KeyD: 'right', ArrowRight: 'right',
};
const joystick = { active: false, x: 0, y: 0 }; // x right, y up, in [-1, 1]
let teleopTimer = 0;

function teleopCommand() {
  if (joystick.active) {
    return { linear_mps: joystick.y * MAX_LINEAR, angular_radps: -joystick.x * MAX_ANGULAR };
  }
  const has = (k) => [...keys].some((code) => KEYMAP[code] === k);
  const lin = (has('fwd') ? 1 : 0) - (has('back') ? 1 : 0);
  const ang = (has('left') ? 1 : 0) - (has('right') ? 1 : 0);
  return { linear_mps: lin * MAX_LINEAR, angular_radps: ang * MAX_ANGULAR };
}

function teleopActive() { return joystick.active || keys.size > 0; }

function sendTeleop() {
  const cmd = teleopCommand();
  const msg = {
    type: 'teleop',
    linear_mps: +cmd.linear_mps.toFixed(3),
    angular_radps: +cmd.angular_radps.toFixed(3),
  };
  const sent = wsSend(msg);
  $('teleop').textContent = teleopActive()
    ? `${sent ? 'sending' : 'not connected'}: ${fmt(msg.linear_mps)} m/s, ${fmt(msg.angular_radps)} rad/s`
    : 'idle';
}

function updateTeleop() {
  if (teleopActive() && !teleopTimer) {
    sendTeleop();
    teleopTimer = setInterval(sendTeleop, TELEOP_PERIOD_MS);
  } else if (!teleopActive() && teleopTimer) {
    clearInterval(teleopTimer);
    teleopTimer = 0;
    sendTeleop(); // zero on release
  } else if (teleopActive()) {
    sendTeleop(); // direction changed: send now
  }
}

function typingInField(e) { return e.target instanceof HTMLInputElement; }

window.addEventListener('keydown', (e) => {
  if (!(e.code in KEYMAP) || typingInField(e)) return;
  e.preventDefault();
  if (e.repeat || keys.has(e.code)) return;
  keys.add(e.code);
  updateTeleop();
});
window.addEventListener('keyup', (e) => {
  if (!keys.delete(e.code)) return;
  updateTeleop();
});
window.addEventListener('blur', () => {
  keys.clear();
  joystick.active = false;
  updateTeleop();
});

const joy = $('joystick');
const knob = joy.querySelector('.knob');
function joyMove(e) {
  const r = joy.getBoundingClientRect();
  const radius = r.width / 2;
  let dx = (e.clientX - r.left - radius) / radius;
  let dy = (e.clientY - r.top - radius) / radius;
  const len = Math.hypot(dx, dy);
  if (len > 1) { dx /= len; dy /= len; }
  joystick.x = dx;
  joystick.y = -dy;
  knob.style.transform = `translate(${dx * (radius - 24)}px, ${dy * (radius - 24)}px)`;
}
joy.addEventListener('pointerdown', (e) => {
  joy.setPointerCapture(e.pointerId);
  joystick.active = true;
  joyMove(e);
  updateTeleop();
});
joy.addEventListener('pointermove', (e) => { if (joystick.active) { joyMove(e); updateTeleop(); } });
const joyEnd = () => {
  if (!joystick.active) return;
  joystick.active = false;
  joystick.x = 0;
  joystick.y = 0;
  knob.style.transform = '';
  updateTeleop();
};
joy.addEventListener('pointerup', joyEnd);
joy.addEventListener('pointercancel', joyEnd);

// ---------------------------------------------------------------- e-stop

$('estop').addEventListener('click', async () => {
  try { await rest('POST', '/estop', undefined, false); say('e-stop latched'); } catch (e) { say(`e-stop: ${e.message}`); }
});
$('release').addEventListener('click', async () => {
  try { await rest('POST', '/estop/release'); say('e-stop released'); } catch (e) { say(`release: ${e.message}`); }
});

// ---------------------------------------------------------------- token form

$('token-form').addEventListener('submit', (e) => {
  e.preventDefault();
  token.set($('token').value.trim());
  say('token saved');
  ws?.close(); // reconnect to authenticate with the new token
});

// ---------------------------------------------------------------- start

// ---------------------------------------------------------------- live input health

// A live source (ros2 / v4l2, docs/config.md "Health of live input") shows its streams from
// /metrics every 2 s: up or stopped, rate, rejected and dropped counts (drops by reason: unpaired,
// overflow, missing, engine behind). Hidden for sim/dataset.
// The same read gives the loop-closure counters.
function parseSourceMetrics(text) {
  const streams = new Map();
  const re = /^robotd_source_(up|rate_hz|rejected_total|dropped_total)\{([^}]*)\} (\S+)$/gm;
  for (const m of text.matchAll(re)) {
    const stream = /stream="([^"]+)"/.exec(m[2])?.[1];
    if (!stream) continue;
    const s = streams.get(stream) ?? { up: 0, rate: 0, rejected: 0, dropped: 0, drops: {} };
    const v = Number(m[3]);
    if (m[1] === 'up') s.up = v;
    else if (m[1] === 'rate_hz') s.rate = v;
    else if (m[1] === 'rejected_total') s.rejected += v;
    else {
      s.dropped += v;
      const reason = /reason="([^"]+)"/.exec(m[2])?.[1];
      if (reason && v > 0) s.drops[reason] = v;
    }
    streams.set(stream, s);
  }
  return streams;
}

// The loop-closure counters (robotd_slam_loop_corrections_total{kind}).
function parseLoopMetrics(text) {
  const loops = { loop: 0, relocalization: 0, map_localized: 0 };
  for (const m of text.matchAll(/^robotd_slam_loop_corrections_total\{kind="([a-z_]+)"\} (\S+)$/gm)) {
    if (m[1] in loops) loops[m[1]] = Number(m[2]);
  }
  return loops;
}

async function pollMetrics() {
  try {
    const res = await fetch(API + '/metrics');
    const text = await res.text();
    model.loops = parseLoopMetrics(text);
    renderLoops();
    const streams = parseSourceMetrics(text);
    $('live-panel').hidden = streams.size === 0;
    $('live').replaceChildren(...[...streams].map(([name, s]) => {
      const li = document.createElement('li');
      li.textContent = `${name}: ${s.up ? 'up' : 'STOPPED'} ${fmt(s.rate, 1)} Hz` +
        (s.rejected || s.dropped ? `, ${s.rejected} rejected, ${s.dropped} dropped` : '') +
        (s.dropped ? ` (${Object.entries(s.drops).map(([r, n]) => `${r.replaceAll('_', ' ')} ${n}`).join(', ')})` : '');
      li.className = s.up ? 'ok' : 'bad';
      return li;
    }));
  } catch { /* the connection badge says so */ }
}

function frame() {
  drawMap();
  drawSlip();
  renderCounts();
  requestAnimationFrame(frame);
}

tokenFromFragment();
window.addEventListener('hashchange', tokenFromFragment);
$('token').value = token.get();
connect();
requestAnimationFrame(frame);
pollMetrics();
setInterval(pollMetrics, 2000);

// For tests and debugging.
window.__dashboard = {
  stats: () => ({
    connection: model.connection,
    authed: model.authed,
    estimated: series.estimated.points.length,
    ground_truth: series.ground_truth.points.length,
    slip: series.slip.points.length,
    goal: model.goal ? { ...model.goal } : null,
    goalHttpStatus: model.goalHttpStatus,
    estop: model.state?.estop ?? null,
    mapVersion: model.map?.version ?? 0,
    mapCells: model.map ? model.map.grid.width * model.map.grid.height : 0,
    loops: { ...model.loops },
    loopMarks: model.loopMarks.length,
    estimatedLoads: series.estimated.loads,
    estimatedRevision: series.estimated.revision,
  }),
  // A server message as if it came over the WebSocket (tests).
  handleMessage,
  view,
};
