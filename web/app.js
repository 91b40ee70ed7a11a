// The facebox status page's logic (docs/API.md). Status by polling /api/status every second,
// per-frame data from the WebSocket /api/stream. A phone must cope with 30+ messages a second,
// so messages only store data; drawing happens in requestAnimationFrame at capped rates (bars
// 20 Hz, markers 4 Hz, the plot adaptively). No framework and nothing loaded from outside.
'use strict';
(() => {
const $ = (id) => document.getElementById(id);
const TOKEN_KEY = 'facebox.token';
const PLOT_MS = 10000;           // the rolling plot's width
const PLOT_MIN_GAP_MS = 1000 / 60;  // at most 60 samples a second go into the plot
const PLOT_CAPACITY = 640;

// ---------------------------------------------------------------------------------------------
// Small helpers
function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === 'class') e.className = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}
function setText(e, text) { if (e.textContent !== text) e.textContent = text; }
function showError(e, text) { setText(e, text || ''); e.hidden = !text; }
const clamp01 = (v) => (v > 1 ? 1 : v > 0 ? v : 0);
const fixed = (v, d = 1) => (typeof v === 'number' && isFinite(v) ? v.toFixed(d) : '–');
function localTime(utc) {
  const d = new Date(utc);
  return isNaN(d) ? String(utc || '') : d.toLocaleString();
}

// Two taps for anything that throws work away (RESET, delete): the first arms for 3 s.
function confirmTap(btn, armedLabel, action) {
  const label = btn.textContent;
  let timer = 0;
  const disarm = () => { clearTimeout(timer); btn.classList.remove('armed'); btn.textContent = label; };
  btn.addEventListener('click', () => {
    if (!btn.classList.contains('armed')) {
      btn.classList.add('armed');
      btn.textContent = armedLabel;
      timer = setTimeout(disarm, 3000);
      return;
    }
    disarm();
    action();
  });
}

// ---------------------------------------------------------------------------------------------
// Token and requests that change state. A 401 asks for the token once (a form, kept in
// localStorage) and retries; a second 401 means it was wrong and asks again.
let tokenAsk = null;
let tokenResolve = null;
function storedToken() { try { return localStorage.getItem(TOKEN_KEY) || ''; } catch { return ''; } }
function storeToken(t) {
  try { if (t) localStorage.setItem(TOKEN_KEY, t); else localStorage.removeItem(TOKEN_KEY); } catch { /* private mode */ }
  setText($('btn-token'), storedToken() ? 'token ✓' : 'token');
}
function askToken(rejected) {
  if (tokenAsk) return tokenAsk;
  setText($('token-why'), rejected ? 'The box did not accept that token. It is http.token in facebox.toml.'
                                   : 'This box needs a token (http.token in facebox.toml) to change anything.');
  $('token-input').value = '';
  tokenAsk = new Promise((resolve) => { tokenResolve = resolve; });
  $('token-dialog').showModal();
  return tokenAsk;
}
function finishTokenAsk(given) {
  const dlg = $('token-dialog');
  if (dlg.open) dlg.close();
  const resolve = tokenResolve;
  tokenAsk = tokenResolve = null;
  if (resolve) resolve(given);
}
$('token-form').addEventListener('submit', (e) => {
  e.preventDefault();
  const t = $('token-input').value.trim();
  if (!t) return;
  storeToken(t);
  finishTokenAsk(true);
});
$('token-cancel').addEventListener('click', () => finishTokenAsk(false));
$('token-clear').addEventListener('click', () => { storeToken(''); finishTokenAsk(false); });
$('token-dialog').addEventListener('cancel', () => finishTokenAsk(false));
$('btn-token').addEventListener('click', () => askToken(false));

async function api(method, path, body) {
  for (let attempt = 0; ; ++attempt) {
    const token = storedToken();
    const init = { method, headers: {}, cache: 'no-store' };
    if (token) init.headers.Authorization = 'Bearer ' + token;
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    let res;
    try { res = await fetch(path, init); } catch { throw new Error('the box does not answer'); }
    let data = null;
    try { data = await res.json(); } catch { /* not JSON */ }
    if (res.status === 401 && attempt < 3) {
      if (!(await askToken(token !== ''))) throw new Error('a token is needed for that');
      continue;
    }
    if (!res.ok) throw new Error((data && data.error) || `${res.status} ${res.statusText}`);
    return data || {};
  }
}
async function getJson(path, timeoutMs = 3000) {
  const ctl = new AbortController();
  const timer = setTimeout(() => ctl.abort(), timeoutMs);
  try {
    const res = await fetch(path, { cache: 'no-store', signal: ctl.signal });
    if (!res.ok) throw new Error(`${path}: ${res.status}`);
    return await res.json();
  } finally { clearTimeout(timer); }
}

// ---------------------------------------------------------------------------------------------
// Status, polled every second (4 Hz while a pose is being captured, 5 s in a hidden tab).
let status = null;
let online = null;
let statusTimer = 0;
let takeKey = '';
let profileKey = '';
async function pollStatus() {
  clearTimeout(statusTimer);
  try {
    status = await getJson('/api/status', 2500);
    if (online === false) startPreview();  // the box came back: its MJPEG stream ended
    online = true;
    renderStatus(status);
  } catch {
    online = false;
    setState('offline', 'offline');
  }
  const capturing = status && status.calibration && status.calibration.capturing;
  statusTimer = setTimeout(pollStatus, document.hidden ? 5000 : capturing ? 250 : 1000);
}
function setState(text, cls) {
  const s = $('state');
  setText(s, text);
  s.className = 'badge ' + cls;
}

function renderStatus(s) {
  const box = (s.box && s.box.name) || '';
  setText($('box-name'), box);
  if (box && document.title !== `facebox · ${box}`) document.title = `facebox · ${box}`;
  renderSlip(s.slip);
  setState(s.state || '?', String(s.state || '').replace(/\s+/g, '-'));
  $('rec').hidden = !(s.take && s.take.recording);
  setText($('fps'), fixed(s.fps));
  const lat = s.latency_ms || {};
  setText($('latency'), `${fixed(lat.p50)} / ${fixed(lat.p99)} ms`);
  $('btn-token').hidden = !s.auth_required && !storedToken();
  renderTimecode(s.timecode);
  renderCalibration(s.calibration);
  renderTake(s.take);
  renderProfile(s.profile);
  renderCamera(s);
  renderOutputs(s.outputs || []);
  const cam = s.camera || {};
  if (cam.width > 0 && cam.height > 0) {
    $('preview').parentElement.style.aspectRatio = `${cam.width} / ${cam.height}`;
  }
  if (!streamLive()) {  // no WebSocket: the status's copy of the latest frame, once a second
    if (Array.isArray(s.markers)) { live.markers = s.markers; dirty.markers = true; }
    if (Array.isArray(s.blendshapes)) {
      const w = {};
      for (const b of s.blendshapes) w[b.name] = b.value;
      setWeights(w, performance.now());
    }
    if (Array.isArray(s.residuals)) {
      const r = {};
      for (const x of s.residuals) r[x.region] = x.value;
      live.residuals = r;
    }
  }
}

// Timecode (docs/TIMECODE.md): the status says the rate, the source and the clock's state
// once a second; the stream's frames tick the timecode itself.
function renderTimecode(tc) {
  if (!tc) return;
  if (!streamLive() && tc.current) setText($('timecode'), tc.current);
  let src = `@${tc.rate} ${tc.using || tc.source}`;
  if (tc.source === 'ltc' && tc.ltc) src += tc.ltc.locked ? ' (locked)' : ' (no LTC)';
  setText($('tc-source'), src);
  const warn = $('clock-warning');
  setText(warn, tc.warning ? `clock: ${tc.warning}` : '');
  warn.hidden = !tc.warning;
}
function timecodeRows(tc) {
  if (!tc) return [];
  const c = tc.clock || {};
  const rows = [['timecode', `${tc.current} @ ${tc.rate} fps, from ${tc.using || tc.source}` +
                            (tc.source !== (tc.using || tc.source) ? ` (configured: ${tc.source})` : '')],
                ['clock', `${c.synchronised ? 'synchronised' : 'NOT synchronised'} · est. error ` +
                          `${fixed(c.est_error_us / 1000)} ms · max ${fixed(c.max_error_us / 1000)} ms`]];
  if (tc.ltc) {
    const l = tc.ltc;
    rows.push(['LTC', `${l.device}: ${l.locked ? 'locked' : 'not locked'}` +
                      (l.last ? ` · last ${l.last}` : '') + (l.rate ? ` @ ${l.rate}` : '') +
                      (typeof l.offset_ms === 'number' ? ` · LTC − clock ${fixed(l.offset_ms)} ms` : '') +
                      (l.error ? ` · ${l.error}` : '')]);
  }
  return rows;
}

// Helmet slip, from the rigid markers (docs/CONFIG.md, `rigid`): shown only when the layout has
// rigid markers and a profile is active.
function renderSlip(slip) {
  if (!slip || !slip.rigid_markers) { setText($('slip'), ''); return; }
  const dist = Math.hypot(slip.dx, slip.dy);
  setText($('slip'), `· helmet slip ${dist.toFixed(1)} px, ${slip.angle_deg.toFixed(1)}°` +
    (Math.abs(slip.scale - 1) >= 0.005 ? `, scale ${slip.scale.toFixed(3)}` : ''));
}

// ---------------------------------------------------------------------------------------------
// Calibration
let calError = { text: '', until: 0 };
function renderCalibration(c) {
  if (!c) return;
  let step = 'not calibrating';
  if (c.active) {
    step = `step ${c.step + 1} of ${c.steps}` + (c.step === 0 ? ': rest pose' : '');
    if (c.capturing) step += ' · capturing';
  }
  setText($('cal-step'), step);
  setText($('cal-group'), !c.active ? '–' : c.step === 0 ? 'rest (relaxed face)' : c.group || '–');
  const shapes = (c.active && c.blendshapes) || [];
  const chips = $('cal-shapes');
  if (chips.dataset.key !== shapes.join()) {
    chips.dataset.key = shapes.join();
    chips.replaceChildren(...shapes.map((b) => el('span', {}, b)));
  }
  setText($('cal-instruction'), c.instruction || '');
  const prog = $('cal-progress');
  prog.hidden = !c.capturing;
  prog.max = Math.max(1, c.capture_frames || 1);
  prog.value = c.captured_frames || 0;
  const local = performance.now() < calError.until ? calError.text : '';
  showError($('cal-error'), local || c.last_error || '');
}
function calibrationButton(id, action) {
  const btn = $(id);
  const run = async () => {
    btn.disabled = true;
    try {
      const data = await api('POST', '/api/calibration/' + action);
      calError = { text: '', until: 0 };
      if (data.calibration) renderCalibration(data.calibration);
    } catch (e) {
      calError = { text: `${action.toUpperCase()}: ${e.message}`, until: performance.now() + 6000 };
      showError($('cal-error'), calError.text);
    } finally {
      btn.disabled = false;
      pollStatus();
    }
  };
  if (action === 'reset') confirmTap(btn, 'tap again', run);
  else btn.addEventListener('click', run);
}
calibrationButton('btn-rest', 'rest');
calibrationButton('btn-pose', 'pose');
calibrationButton('btn-back', 'back');
calibrationButton('btn-reset', 'reset');

// ---------------------------------------------------------------------------------------------
// Takes and profiles
function renderTake(t) {
  t = t || {};
  const rec = !!t.recording;
  setText($('take-status'), rec
    ? `recording “${t.name || t.id}” · ${fixed(t.duration_s)} s · ${t.frames ?? 0} frames`
    : 'not recording');
  $('take-start').disabled = rec;
  $('take-stop').disabled = !rec;
  if (t.last_error && !takeErrorLocal) showError($('take-error'), t.last_error);
  const key = `${rec}|${t.id || ''}`;
  if (key !== takeKey) { takeKey = key; loadTakes(); }
}
let takeErrorLocal = false;
function takeError(text) {
  takeErrorLocal = !!text;
  showError($('take-error'), text);
  if (text) setTimeout(() => { takeErrorLocal = false; }, 6000);
}
async function takeAction(path, body) {
  try {
    const data = await api('POST', path, body);
    takeError('');
    if (data.take) renderTake(data.take);
  } catch (e) { takeError(e.message); }
  loadTakes();
  pollStatus();
}
$('take-form').addEventListener('submit', (e) => {
  e.preventDefault();
  const name = $('take-name').value.trim();
  takeAction('/api/takes/start', name ? { name } : undefined);
});
$('take-stop').addEventListener('click', () => takeAction('/api/takes/stop'));

async function loadTakes() {
  let takes;
  try { takes = await getJson('/api/takes'); } catch { return; }
  const list = $('takes');
  if (!Array.isArray(takes) || takes.length === 0) {
    list.replaceChildren(el('li', { class: 'dim' }, 'no takes yet'));
    return;
  }
  list.replaceChildren(...takes.map((t) => {
    const base = '/api/takes/' + encodeURIComponent(t.id);
    const recording = t.state === 'recording';
    const del = el('button', { type: 'button', class: 'danger small', disabled: recording,
                               'aria-label': `delete take ${t.name || t.id}` }, 'delete');
    confirmTap(del, 'tap again', async () => {
      try { await api('DELETE', base); takeError(''); } catch (e) { takeError(e.message); }
      loadTakes();
    });
    return el('li', {},
      el('span', { class: 'grow' }, el('strong', {}, t.name || t.id), el('br'),
         el('span', { class: 'dim small-text' },
            `${localTime(t.started_utc)} · ${fixed(t.duration_s)} s · ${t.frames} frames` +
            (t.state && t.state !== 'done' ? ` · ${t.state}` : ''))),
      el('span', { class: 'actions' },
         el('a', { href: base + '/weights.csv', download: `${t.id}-weights.csv` }, 'weights.csv'),
         el('a', { href: base + '/markers.csv', download: `${t.id}-markers.csv` }, 'markers.csv'),
         del));
  }));
}

function renderProfile(p) {
  p = p || {};
  const parts = [p.name ? `active profile: ${p.name}` : 'no profile: calibrate first'];
  if (p.error) parts.push(`error: ${p.error}`);
  for (const w of p.warnings || []) parts.push(`warning: ${w}`);
  setText($('profile-status'), parts.join(' · '));
  const key = p.name || '';
  if (key !== profileKey) { profileKey = key; loadProfiles(); }
}
async function loadProfiles() {
  let profiles;
  try { profiles = await getJson('/api/profiles'); } catch { return; }
  const list = $('profiles');
  if (!Array.isArray(profiles) || profiles.length === 0) {
    list.replaceChildren(el('li', { class: 'dim' }, 'no saved profiles'));
    return;
  }
  list.replaceChildren(...profiles.map((p) => el('li', {},
    el('span', { class: 'grow' }, el('strong', {}, p.name), ' ',
       el('span', { class: 'dim small-text' }, localTime(p.created_utc))),
    p.active ? el('span', { class: 'active' }, 'active')
      : el('button', { type: 'button', class: 'small', 'aria-label': `activate profile ${p.name}`,
                       onclick: async () => {
                         try { await api('POST', `/api/profiles/${encodeURIComponent(p.name)}/activate`); takeError(''); }
                         catch (e) { takeError(`activate ${p.name}: ${e.message}`); }
                         loadProfiles();
                         pollStatus();
                       } }, 'activate'))));
}

// ---------------------------------------------------------------------------------------------
// Camera, pipeline and outputs
function renderCamera(s) {
  const c = s.camera || {};
  const rows = [
    ['camera', `${c.state || '?'}${c.streaming ? '' : ' (not streaming)'}`],
    ['source', [c.backend, c.device].filter(Boolean).join(' ')],
    ['model', c.description],
    ['mode', c.width ? `${c.width}×${c.height} @ ${fixed(c.fps)} fps ${c.pixel_format || ''}` : ''],
    ['error', c.error],
    ['lens', s.lens ? `${s.lens.model}, corrected (fx ${fixed(s.lens.fx)}, k1 ${s.lens.k1.toFixed(3)})` : 'none (positions as the picture gives them)'],
    ['camera frames', `${c.frames ?? 0} · bad ${c.bad_frames ?? 0} · dropped ${c.dropped ?? 0} · losses ${c.losses ?? 0}`],
  ];
  const u = c.usb;
  if (u) {
    rows.push(['USB', `${[u.manufacturer, u.product].filter(Boolean).join(' ')} (${u.vendor_id}:${u.product_id})` +
                      `${u.serial ? ' serial ' + u.serial : ''}${u.speed ? ', ' + u.speed : ''}`]);
  }
  const st = s.stages_us || {};
  rows.push(['pipeline', `${s.frames ?? 0} frames · ${s.dropped_frames ?? 0} dropped`]);
  rows.push(['stages', Object.entries(st).map(([k, v]) => `${k} ${fixed(v)} µs`).join(' · ')]);
  rows.push(...timecodeRows(s.timecode));
  rows.push(['uptime', formatUptime(s.uptime_s)]);
  rows.push(['buttons', s.buttons]);
  rows.push(['page viewers', String(s.websocket_clients ?? '–')]);
  const shown = rows.filter(([, v]) => v);
  const dl = $('camera');
  const key = JSON.stringify(shown);
  if (dl.dataset.key === key) return;
  dl.dataset.key = key;
  dl.replaceChildren(...shown.flatMap(([k, v]) => [el('dt', {}, k), el('dd', {}, v)]));
}
function formatUptime(sec) {
  if (typeof sec !== 'number') return '';
  const h = Math.floor(sec / 3600), m = Math.floor((sec % 3600) / 60), x = Math.floor(sec % 60);
  return h ? `${h} h ${m} min` : m ? `${m} min ${x} s` : `${x} s`;
}
function renderOutputs(outputs) {
  const list = $('outputs');
  const key = JSON.stringify(outputs);
  if (list.dataset.key === key) return;
  list.dataset.key = key;
  if (outputs.length === 0) { list.replaceChildren(el('li', { class: 'dim' }, 'none')); return; }
  list.replaceChildren(...outputs.map((o) => el('li', {},
    el('span', { class: 'grow' }, el('strong', {}, o.type), ` → ${o.target}`),
    el('span', { class: o.errors ? 'error small-text' : 'dim small-text' },
       `${o.packets} packets · ${o.errors} errors`))));
}

// ---------------------------------------------------------------------------------------------
// Live frames: the WebSocket, reconnecting with backoff; closed while the tab is hidden.
const live = { markers: [], residuals: {}, solved: true, names: [], values: new Float32Array(0) };
const dirty = { bars: false, markers: false, plot: false };
let ws = null;
let wsDelay = 500;
let wsTimer = 0;
let lastMessageAt = 0;
let messages = 0;
const streamLive = () => ws !== null && ws.readyState === WebSocket.OPEN && performance.now() - lastMessageAt < 3000;

function connectStream() {
  clearTimeout(wsTimer);
  if (document.hidden || ws) return;
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/stream`;
  let sock;
  try { sock = new WebSocket(url); } catch { scheduleReconnect(); return; }
  ws = sock;
  sock.onopen = () => { wsDelay = 500; };
  sock.onmessage = (ev) => {
    let m;
    try { m = JSON.parse(ev.data); } catch { return; }
    if (m.type !== 'frame') return;
    const now = performance.now();
    lastMessageAt = now;
    ++messages;
    live.solved = m.solved !== false;
    if (m.weights) setWeights(m.weights, now);
    if (m.markers) { live.markers = m.markers; dirty.markers = true; }
    if (m.residuals) live.residuals = m.residuals;
    if (m.timecode) setText($('timecode'), m.timecode);
  };
  sock.onclose = () => {
    if (ws === sock) { ws = null; scheduleReconnect(); }
  };
  sock.onerror = () => sock.close();
}
function scheduleReconnect() {
  clearTimeout(wsTimer);
  if (document.hidden) return;
  wsTimer = setTimeout(connectStream, wsDelay + Math.random() * 250);
  wsDelay = Math.min(wsDelay * 2, 10000);
}
setInterval(() => {  // messages a second, for the header
  const text = ws && ws.readyState === WebSocket.OPEN ? `stream: ${messages}/s` : 'stream: off';
  setText($('link'), text);
  $('link').classList.toggle('dim', messages === 0);
  messages = 0;
}, 1000);

// ---------------------------------------------------------------------------------------------
// Weights: bars and the rolling plot's ring buffer (times + one row of values per sample).
const plot = { times: new Float64Array(PLOT_CAPACITY), values: new Float32Array(0), head: 0, count: 0,
               hidden: new Set(), colors: [] };
function setWeights(weights, now) {
  const names = Object.keys(weights);
  if (names.length !== live.names.length || names.some((n, i) => n !== live.names[i])) rebuildWeights(names);
  const v = live.values;
  for (let i = 0; i < names.length; ++i) v[i] = Number(weights[names[i]]) || 0;
  dirty.bars = true;
  const newest = plot.count ? plot.times[(plot.head + PLOT_CAPACITY - 1) % PLOT_CAPACITY] : -Infinity;
  if (now - newest < PLOT_MIN_GAP_MS) return;
  plot.times[plot.head] = now;
  plot.values.set(v, plot.head * names.length);
  plot.head = (plot.head + 1) % PLOT_CAPACITY;
  plot.count = Math.min(plot.count + 1, PLOT_CAPACITY);
  dirty.plot = true;
}
function rebuildWeights(names) {
  live.names = names;
  live.values = new Float32Array(names.length);
  plot.values = new Float32Array(PLOT_CAPACITY * names.length);
  plot.head = plot.count = 0;
  plot.colors = names.map((_, i) => `hsl(${(i * 137.5) % 360} 75% ${darkScheme() ? 62 : 42}%)`);
  const list = $('weights');
  list.replaceChildren(...names.map((n, i) => {
    const li = el('li', { tabindex: '0', role: 'button', 'aria-pressed': String(!plot.hidden.has(n)),
                          title: `${n}: tap to hide or show its line in the plot` },
      el('span', { class: 'sw', style: `background:${plot.colors[i]}`, 'aria-hidden': 'true' }),
      el('span', { class: 'name' }, n),
      el('span', { class: 'track', 'aria-hidden': 'true' }, el('span', { class: 'fill' })),
      el('span', { class: 'val' }, '0.00'));
    li.classList.toggle('off', plot.hidden.has(n));
    const toggle = () => {
      if (plot.hidden.has(n)) plot.hidden.delete(n); else plot.hidden.add(n);
      li.classList.toggle('off', plot.hidden.has(n));
      li.setAttribute('aria-pressed', String(!plot.hidden.has(n)));
      dirty.plot = true;
    };
    li.addEventListener('click', toggle);
    li.addEventListener('keydown', (e) => { if (e.key === 'Enter' || e.key === ' ') { e.preventDefault(); toggle(); } });
    return li;
  }));
  live.barEls = [...list.children].map((li) => ({ fill: li.querySelector('.fill'), val: li.querySelector('.val') }));
}
const darkScheme = () => !matchMedia('(prefers-color-scheme: light)').matches;

function updateBars() {
  const v = live.values;
  for (let i = 0; i < v.length; ++i) {
    const b = live.barEls[i];
    b.fill.style.transform = `scaleX(${clamp01(v[i]).toFixed(3)})`;
    setText(b.val, v[i].toFixed(2));
  }
  const calibrating = status && status.calibration && status.calibration.active;
  setText($('solved'), live.solved ? '' : calibrating ? '(calibrating: the pose to make, animated)' : '(not solved)');
  const r = Object.entries(live.residuals || {}).map(([k, x]) => `${k} ${fixed(x, 2)}`).join(' · ');
  setText($('residuals'), r || '–');
}

const canvas = $('plot');
const ctx = canvas.getContext('2d');
const theme = { line: '', dim: '' };
function readTheme() {
  const css = getComputedStyle(document.documentElement);
  theme.line = css.getPropertyValue('--line');
  theme.dim = css.getPropertyValue('--dim');
}
let plotCost = 2;  // ms per draw, smoothed: the plot redraws at most every 4 x that (>= 33 ms)
function drawPlot(now) {
  const t0 = performance.now();
  const dpr = Math.min(window.devicePixelRatio || 1, 2);  // sharper costs a phone too much
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (w === 0 || h === 0) return;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const pad = 8, left = 26, top = pad, ph = h - 2 * pad - 12;
  const y = (v) => top + (1 - clamp01(v)) * ph;
  const x = (t) => left + (w - left - pad) * (1 - (now - t) / PLOT_MS);
  ctx.strokeStyle = theme.line;
  ctx.fillStyle = theme.dim;
  ctx.font = '11px system-ui, sans-serif';
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (const v of [0, 0.5, 1]) {
    ctx.moveTo(left, Math.round(y(v)) + 0.5);
    ctx.lineTo(w - pad, Math.round(y(v)) + 0.5);
    ctx.fillText(v.toFixed(1), 2, y(v) + 4);
  }
  const tick = w < 500 ? 5 : 2;
  for (let s = 0; s <= PLOT_MS / 1000; s += tick) {
    const xs = Math.round(x(now - s * 1000)) + 0.5;
    ctx.moveTo(xs, top);
    ctx.lineTo(xs, top + ph);
    ctx.fillText(s ? `-${s}s` : 'now', xs - (s ? 10 : 24), h - 3);
  }
  ctx.stroke();
  const n = live.names.length;
  ctx.lineWidth = 1.6;
  ctx.lineJoin = 'round';
  const first = (plot.head + PLOT_CAPACITY - plot.count) % PLOT_CAPACITY;
  for (let k = 0; k < n; ++k) {
    if (plot.hidden.has(live.names[k])) continue;
    ctx.strokeStyle = plot.colors[k];
    ctx.beginPath();
    let started = false;
    for (let j = 0; j < plot.count; ++j) {
      const i = (first + j) % PLOT_CAPACITY;
      const t = plot.times[i];
      if (now - t > PLOT_MS) continue;
      const px = x(t), py = y(plot.values[i * n + k]);
      if (started) ctx.lineTo(px, py); else { ctx.moveTo(px, py); started = true; }
    }
    ctx.stroke();
  }
  plotCost = 0.9 * plotCost + 0.1 * (performance.now() - t0);
}

// ---------------------------------------------------------------------------------------------
// Markers table: rows built when the names change, cells updated in place.
let markerRows = [];
function updateMarkers() {
  const ms = live.markers || [];
  const tbody = $('markers').tBodies[0];
  if (ms.length !== markerRows.length || ms.some((m, i) => m.name !== markerRows[i].name)) {
    markerRows = ms.map((m) => {
      const tr = el('tr', {}, el('td', {}, m.name), el('td'), el('td'), el('td'));
      return { name: m.name, tr, cells: tr.cells };
    });
    tbody.replaceChildren(...markerRows.map((r) => r.tr));
  }
  let lost = 0;
  ms.forEach((m, i) => {
    const r = markerRows[i];
    lost += m.lost ? 1 : 0;
    setText(r.cells[1], fixed(m.x));
    setText(r.cells[2], fixed(m.y));
    setText(r.cells[3], m.lost ? 'LOST' : 'ok');
    r.tr.classList.toggle('lost', !!m.lost);
  });
  setText($('markers-summary'), ms.length ? `${ms.length - lost} of ${ms.length} tracked` : '');
}

// One animation loop does all drawing, each part at its own capped rate; parts off screen (a
// phone shows one or two cards at a time) only once a second.
const last = { bars: 0, markers: 0, plot: 0 };
const onScreen = { bars: true, markers: true, plot: true };
if ('IntersectionObserver' in window) {
  const parts = new Map([[$('weights'), 'bars'], [$('markers'), 'markers'], [canvas, 'plot']]);
  const io = new IntersectionObserver((entries) => {
    for (const e of entries) onScreen[parts.get(e.target)] = e.isIntersecting;
  });
  for (const target of parts.keys()) io.observe(target);
}
const due = (part, now, gap) => now - last[part] >= (onScreen[part] ? gap : 1000);
function frame(now) {
  requestAnimationFrame(frame);
  if (dirty.bars && due('bars', now, 50)) { dirty.bars = false; last.bars = now; updateBars(); }
  if (dirty.markers && due('markers', now, 250)) { dirty.markers = false; last.markers = now; updateMarkers(); }
  if ((dirty.plot && due('plot', now, Math.max(33, 4 * plotCost))) || now - last.plot >= 1000) {
    dirty.plot = false;
    last.plot = now;
    drawPlot(now);
  }
}

// ---------------------------------------------------------------------------------------------
// Preview: the MJPEG stream; if it fails, /snapshot.jpg every half second, trying the stream
// again every 30 s. Paused in a hidden tab so the box encodes nothing for nobody.
const preview = $('preview');
let previewMode = 'mjpeg';
let previewTimer = 0;
let snapshotUrl = '';
let mjpegRetryAt = 0;
function startPreview() {
  clearTimeout(previewTimer);
  previewMode = 'mjpeg';
  $('preview-note').hidden = true;
  preview.src = '/preview.mjpeg';
}
function previewFailed() {
  if (previewMode !== 'mjpeg') return;
  previewMode = 'snapshot';
  mjpegRetryAt = performance.now() + 30000;
  setText($('preview-note'), 'live preview stream unavailable: showing snapshots');
  $('preview-note').hidden = false;
  snapshotLoop();
}
preview.addEventListener('error', previewFailed);
// The stream may have failed before this script ran (the <img> starts loading first).
if (preview.complete && preview.naturalWidth === 0) previewFailed();
async function snapshotLoop() {
  clearTimeout(previewTimer);
  if (previewMode !== 'snapshot' || document.hidden) return;
  if (performance.now() > mjpegRetryAt) { startPreview(); return; }
  let delay = 500;
  try {
    const res = await fetch('/snapshot.jpg', { cache: 'no-store' });
    if (!res.ok) throw new Error(res.status);
    const url = URL.createObjectURL(await res.blob());
    const old = snapshotUrl;
    snapshotUrl = url;
    if (previewMode === 'snapshot') preview.src = url;
    if (old) URL.revokeObjectURL(old);
  } catch { delay = 2000; }
  if (previewMode === 'snapshot') previewTimer = setTimeout(snapshotLoop, delay);
}

document.addEventListener('visibilitychange', () => {
  if (document.hidden) {
    previewMode = 'paused';
    clearTimeout(previewTimer);
    preview.removeAttribute('src');
    if (ws) { const s = ws; ws = null; s.close(); }
  } else {
    startPreview();
    wsDelay = 500;
    connectStream();
    pollStatus();
  }
});
matchMedia('(prefers-color-scheme: light)').addEventListener('change', () => { readTheme(); rebuildWeights(live.names); });
readTheme();

setInterval(() => { if (!document.hidden) { loadTakes(); loadProfiles(); } }, 15000);  // other viewers' changes
storeToken(storedToken());
rebuildWeights([]);
pollStatus();
connectStream();
loadTakes();
loadProfiles();
requestAnimationFrame(frame);
})();
