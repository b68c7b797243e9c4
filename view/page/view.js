// nomopp view: draws the frames of /events on a canvas. No dependencies.
//
// Transform (docs/view.md): the view is a centre (cx, cy) in metres and a scale in pixels
// per metre; a world point (x, y) is drawn at canvas pixel
//   px = W/2 + (x - cx) * scale,   py = H/2 - (y - cy) * scale
// with W x H the canvas size in CSS pixels. Until the user pans or zooms, the view fits the
// selected map: scale = min((W - 2*MARGIN) / width_m, (H - 2*MARGIN) / height_m) and
// (cx, cy) is the map's centre, MARGIN = 36 px.
//
// What was drawn is written into #drawn (hidden): data-* attributes for the map, the
// canvas and the rates, and one <span class="robot"> per robot marker with its pixel.
'use strict';

const MARGIN = 36;
const ACTION_COLOR = { follow: '#1f9d55', wait: '#e6a700', stop: '#d62728' };
const params = new URLSearchParams(location.search);

const S = {
  frame: null,          // latest frame
  details: {},          // robot id -> { plan, replan }
  selected: params.get('map'),
  user: null,           // { cx, cy, scale } once the user panned or zoomed
  img: null,            // { id, version, canvas } of the selected map's cells
  loading: null,        // "id@version" being fetched
  frames: 0,
  arrivals: [],         // times of the latest frames (ms)
  draws: [],            // durations of the latest draws (ms)
  tablesAt: -Infinity,
  W: 0, H: 0,
};

const canvas = document.getElementById('canvas');
const ctx = canvas.getContext('2d');
const stage = document.getElementById('stage');
const drawn = document.getElementById('drawn');
const mapSelect = document.getElementById('map');

// ?canvas=WxH fixes the canvas size (CSS pixels) whatever the window: two headless runs
// (--dump-dom and --screenshot) then draw the same picture.
const fixedSize = (params.get('canvas') || '').match(/^(\d+)x(\d+)$/);

function resize() {
  const r = stage.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  S.W = fixedSize ? Number(fixedSize[1]) : Math.max(1, Math.floor(r.width));
  S.H = fixedSize ? Number(fixedSize[2]) : Math.max(1, Math.floor(r.height));
  canvas.style.width = S.W + 'px';
  canvas.style.height = S.H + 'px';
  canvas.width = Math.round(S.W * dpr);
  canvas.height = Math.round(S.H * dpr);
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
}

function currentMap() {
  if (!S.frame) return null;
  return S.frame.maps.find((m) => m.id === S.selected) || null;
}

function fit(m) {
  const wm = m.width * m.resolution, hm = m.height * m.resolution;
  const scale = Math.max(1e-6, Math.min((S.W - 2 * MARGIN) / wm, (S.H - 2 * MARGIN) / hm));
  return { cx: m.origin.x + wm / 2, cy: m.origin.y + hm / 2, scale };
}

function view() {
  if (S.user) return S.user;
  const m = currentMap();
  return m ? fit(m) : { cx: 0, cy: 0, scale: 20 };
}

function px(v, x, y) {
  return [S.W / 2 + (x - v.cx) * v.scale, S.H / 2 - (y - v.cy) * v.scale];
}

function niceStep(raw) {
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const k of [1, 2, 5, 10]) if (k * p >= raw) return k * p;
  return 10 * p;
}

function loadCells(m) {
  const tag = m.id + '@' + m.version;
  if (S.loading === tag) return;
  S.loading = tag;
  fetch('/api/maps/' + encodeURIComponent(m.id) + '/cells', { cache: 'no-store' })
    .then((r) => (r.ok ? r.arrayBuffer().then((b) => [b, Number(r.headers.get('x-map-version'))]) : Promise.reject(r.status)))
    .then(([buf, version]) => {
      const cells = new Uint8Array(buf);
      if (cells.length !== m.width * m.height) throw new Error('cell count');
      const off = document.createElement('canvas');
      off.width = m.width;
      off.height = m.height;
      const octx = off.getContext('2d');
      const img = octx.createImageData(m.width, m.height);
      const shade = [255, 51, 187];
      for (let cy = 0; cy < m.height; cy++) {
        const row = (m.height - 1 - cy) * m.width; // image rows run top-down, cells bottom-up
        for (let cx = 0; cx < m.width; cx++) {
          const v = shade[cells[cy * m.width + cx]] ?? 255;
          const i = (row + cx) * 4;
          img.data[i] = v; img.data[i + 1] = v; img.data[i + 2] = v; img.data[i + 3] = 255;
        }
      }
      octx.putImageData(img, 0, 0);
      S.img = { id: m.id, version, canvas: off };
      S.loading = null;
      draw();
    })
    .catch(() => { S.loading = null; });
}

function polyline(v, pts, getXY) {
  ctx.beginPath();
  pts.forEach((p, i) => {
    const [x, y] = getXY(p);
    const [a, b] = px(v, x, y);
    if (i === 0) ctx.moveTo(a, b); else ctx.lineTo(a, b);
  });
  ctx.stroke();
}

function arrow(x0, y0, x1, y1) {
  const len = Math.hypot(x1 - x0, y1 - y0);
  if (len < 2) return;
  const ux = (x1 - x0) / len, uy = (y1 - y0) / len, h = Math.min(7, len / 2);
  ctx.beginPath();
  ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
  ctx.moveTo(x1, y1); ctx.lineTo(x1 - h * ux + h * 0.5 * uy, y1 - h * uy - h * 0.5 * ux);
  ctx.moveTo(x1, y1); ctx.lineTo(x1 - h * ux - h * 0.5 * uy, y1 - h * uy + h * 0.5 * ux);
  ctx.stroke();
}

function label(text, x, y, color) {
  ctx.font = '600 12px system-ui, sans-serif';
  ctx.lineWidth = 3;
  ctx.strokeStyle = 'rgba(255,255,255,0.9)';
  ctx.strokeText(text, x, y);
  ctx.fillStyle = color;
  ctx.fillText(text, x, y);
}

function drawAxes(v) {
  const step = niceStep(70 / v.scale);
  const [x0] = [v.cx - S.W / 2 / v.scale];
  const x1 = v.cx + S.W / 2 / v.scale;
  const y0 = v.cy - S.H / 2 / v.scale, y1 = v.cy + S.H / 2 / v.scale;
  ctx.strokeStyle = 'rgba(0,0,0,0.07)';
  ctx.lineWidth = 1;
  ctx.fillStyle = '#555';
  ctx.font = '11px system-ui, sans-serif';
  const digits = step < 1 ? Math.ceil(-Math.log10(step)) : 0;
  ctx.beginPath();
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    const [a] = px(v, x, 0);
    ctx.moveTo(a, 0); ctx.lineTo(a, S.H);
  }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    const [, b] = px(v, 0, y);
    ctx.moveTo(0, b); ctx.lineTo(S.W, b);
  }
  ctx.stroke();
  ctx.fillStyle = 'rgba(255,255,255,0.85)';
  ctx.fillRect(0, S.H - 16, S.W, 16);
  ctx.fillRect(0, 0, 30, S.H - 16);
  ctx.fillStyle = '#444';
  ctx.textAlign = 'center';
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    const [a] = px(v, x, 0);
    if (a > 40) ctx.fillText(x.toFixed(digits), a, S.H - 4);
  }
  ctx.textAlign = 'left';
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    const [, b] = px(v, 0, y);
    if (b < S.H - 20) ctx.fillText(y.toFixed(digits), 2, b + 4);
  }
  ctx.fillText('m', S.W - 14, S.H - 4);
}

function draw() {
  const t0 = performance.now();
  const f = S.frame;
  ctx.clearRect(0, 0, S.W, S.H);
  ctx.fillStyle = '#fafafa';
  ctx.fillRect(0, 0, S.W, S.H);
  const m = currentMap();
  const v = view();
  let mapDrawn = '';
  if (m) {
    const wm = m.width * m.resolution, hm = m.height * m.resolution;
    const [left, top] = px(v, m.origin.x, m.origin.y + hm);
    if (S.img && S.img.id === m.id) {
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(S.img.canvas, left, top, wm * v.scale, hm * v.scale);
      if (S.img.version === m.version) mapDrawn = m.id;
    }
    if (!S.img || S.img.id !== m.id || S.img.version !== m.version) loadCells(m);
    ctx.strokeStyle = '#90a4ae';
    ctx.lineWidth = 1;
    ctx.strokeRect(left, top, wm * v.scale, hm * v.scale);
  }
  drawAxes(v);
  const markers = [];
  let obstaclesDrawn = 0;
  if (f && m) {
    const robots = f.robots.filter((r) => r.map_id === m.id && r.x !== null);
    // Plans, then the last Replans on top.
    for (const r of robots) {
      const d = S.details[r.id];
      if (d && d.plan && d.plan.points.length > 1) {
        ctx.strokeStyle = r.color;
        ctx.globalAlpha = 0.55;
        ctx.lineWidth = 1.5;
        ctx.setLineDash(d.plan.source === 'schedule' ? [5, 4] : []);
        polyline(v, d.plan.points, (p) => p);
        ctx.setLineDash([]);
        ctx.globalAlpha = 1;
      }
    }
    const contacts = {};
    for (const r of robots) {
      const rp = S.details[r.id] && S.details[r.id].replan;
      if (!rp) continue;
      const c = ACTION_COLOR[rp.action] || '#000';
      if (rp.subpath && rp.subpath.length > 1) {
        ctx.strokeStyle = c;
        ctx.lineWidth = 4;
        ctx.globalAlpha = 0.8;
        polyline(v, rp.subpath, (p) => [p.x, p.y]);
        ctx.globalAlpha = 1;
      }
      const at = rp.reason && rp.reason.at;
      if (at) {
        const [a, b] = px(v, at.x, at.y);
        const [ra, rb] = px(v, r.x, r.y);
        ctx.strokeStyle = '#b71c1c';
        ctx.lineWidth = 1;
        ctx.setLineDash([3, 3]);
        ctx.beginPath(); ctx.moveTo(ra, rb); ctx.lineTo(a, b); ctx.stroke();
        ctx.setLineDash([]);
        ctx.lineWidth = 2.5;
        ctx.beginPath();
        ctx.moveTo(a - 6, b - 6); ctx.lineTo(a + 6, b + 6); ctx.moveTo(a - 6, b + 6); ctx.lineTo(a + 6, b - 6);
        ctx.stroke();
        const ttc = rp.reason.time_to_collision_s;
        if (typeof ttc === 'number') label(ttc.toFixed(1) + ' s', a + 8, b - 6, '#b71c1c');
        contacts[r.id] = [a, b];
      }
    }
    for (const o of f.obstacles) {
      if (o.map_id !== m.id) continue;
      const [a, b] = px(v, o.x, o.y);
      const moving = Math.hypot(o.vx, o.vy) > 1e-3;
      ctx.fillStyle = moving ? 'rgba(44,160,44,0.7)' : 'rgba(142,68,173,0.7)';
      ctx.beginPath();
      ctx.arc(a, b, Math.max(2, o.radius * v.scale), 0, 2 * Math.PI);
      ctx.fill();
      if (moving) {
        const [e, g] = px(v, o.x + o.vx, o.y + o.vy);
        ctx.strokeStyle = '#1b5e20';
        ctx.lineWidth = 2;
        arrow(a, b, e, g);
      }
      obstaclesDrawn++;
    }
    for (const r of robots) {
      const [a, b] = px(v, r.x, r.y);
      const rad = Math.max(4, r.radius * v.scale);
      const rp = S.details[r.id] && S.details[r.id].replan;
      if (rp) {
        ctx.strokeStyle = ACTION_COLOR[rp.action] || '#000';
        ctx.lineWidth = 3;
        ctx.beginPath(); ctx.arc(a, b, rad + 4, 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.fillStyle = r.color;
      ctx.beginPath(); ctx.arc(a, b, rad, 0, 2 * Math.PI); ctx.fill();
      ctx.strokeStyle = '#fff';
      ctx.lineWidth = 1.5;
      ctx.stroke();
      // Heading: from the disc's edge outwards, so its centre keeps the robot's colour.
      const hx = Math.cos(r.theta), hy = -Math.sin(r.theta);
      ctx.strokeStyle = '#212121';
      ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(a + hx * rad * 0.5, b + hy * rad * 0.5); ctx.lineTo(a + hx * (rad + 8), b + hy * (rad + 8)); ctx.stroke();
      label(r.id, a + rad + 4, b - rad - 2, r.color);
      markers.push({ r, a, b, rp, contact: contacts[r.id] });
    }
  }
  const dt = performance.now() - t0;
  S.draws.push(dt);
  if (S.draws.length > 200) S.draws.shift();
  report(m, v, mapDrawn, markers, obstaclesDrawn);
  checkReady(mapDrawn, markers);
}

function stats() {
  const n = S.arrivals.length;
  const hz = n > 1 ? (n - 1) * 1000 / (S.arrivals[n - 1] - S.arrivals[0]) : 0;
  const sorted = [...S.draws].sort((a, b) => a - b);
  const mean = sorted.reduce((a, b) => a + b, 0) / Math.max(1, sorted.length);
  const p99 = sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(sorted.length * 0.99))] : 0;
  const max = sorted.length ? sorted[sorted.length - 1] : 0;
  return { hz, mean, p99, max };
}

function esc(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
}

function report(m, v, mapDrawn, markers, obstaclesDrawn) {
  const st = stats();
  const rect = canvas.getBoundingClientRect();
  const a = {
    'map': m ? m.id : '', 'map-version': m ? m.version : '', 'map-drawn': mapDrawn,
    'canvas-w': S.W, 'canvas-h': S.H, 'canvas-left': Math.round(rect.left), 'canvas-top': Math.round(rect.top),
    'scale': v.scale.toFixed(4), 'cx': v.cx.toFixed(4), 'cy': v.cy.toFixed(4), 'fit': S.user ? 0 : 1,
    'robots': markers.length, 'obstacles': obstaclesDrawn, 'frames': S.frames, 'seq': S.frame ? S.frame.seq : 0,
    'draws': S.draws.length, 'sse-hz': st.hz.toFixed(2), 'frame-ms-mean': st.mean.toFixed(3),
    'frame-ms-p99': st.p99.toFixed(3), 'frame-ms-max': st.max.toFixed(3),
  };
  for (const [k, val] of Object.entries(a)) drawn.setAttribute('data-' + k, val);
  drawn.innerHTML = markers.map(({ r, a: x, b: y, rp, contact }) =>
    `<span class="robot" data-id="${esc(r.id)}" data-x="${x.toFixed(2)}" data-y="${y.toFixed(2)}" data-color="${r.color}"` +
    ` data-replan="${rp ? esc(rp.action) : ''}" data-plan-points="${(S.details[r.id] && S.details[r.id].plan) ? S.details[r.id].plan.points.length : 0}"` +
    (contact ? ` data-contact-x="${contact[0].toFixed(2)}" data-contact-y="${contact[1].toFixed(2)}"` : '') + '></span>').join('');
  document.getElementById('rates').textContent =
    `${st.hz.toFixed(1)} updates/s, draw ${st.mean.toFixed(1)} ms (p99 ${st.p99.toFixed(1)})`;
}

function fmt(x, d) { return typeof x === 'number' ? x.toFixed(d) : ''; }

function tables(f, force) {
  const now = performance.now();
  if (!force && now - S.tablesAt < 250) return;
  S.tablesAt = now;
  document.querySelector('#planners tbody').innerHTML = f.planners.map((p) =>
    `<tr><td>${esc(p.instance)}</td><td class="${p.alive ? 'alive' : 'dead'}">${p.alive ? '&#9679;' : '&#9675;'}</td>` +
    `<td>${fmt(p.uptime_s, 0)}</td><td>${p.robots ?? ''}</td><td>${p.replans ?? ''}</td><td>${fmt(p.replan_p99_ms, 2)}</td><td>${p.refused ?? ''}</td></tr>`).join('') ||
    '<tr><td colspan="7">no planner seen</td></tr>';
  const byId = (a, b) => a.id.localeCompare(b.id, undefined, { numeric: true });
  document.querySelector('#robots tbody').innerHTML = f.robots.slice().sort(byId).map((r) =>
    `<tr><td><i class="dot" style="background:${r.color}"></i></td><td class="id">${esc(r.id)}</td><td>${esc(r.state ?? '')}</td>` +
    `<td>${fmt(r.speed, 2)}</td><td>${fmt(r.left_m, 1)}</td><td>${r.replans}</td><td>${r.waits}</td>` +
    `<td style="color:${ACTION_COLOR[r.action] || '#000'}">${r.action ?? ''}</td></tr>`).join('');
  const refused = Object.entries(f.refused).filter(([, n]) => n > 0).map(([k, n]) => `${k} ${n}`);
  document.getElementById('refused').textContent = refused.length ? 'refused: ' + refused.join(', ') : '';
  document.getElementById('prefix').textContent = f.prefix;
}

function syncMaps(f) {
  if (!f.maps.some((m) => m.id === S.selected)) {
    // The map most robots are on, else the first.
    const count = {};
    for (const r of f.robots) if (r.map_id) count[r.map_id] = (count[r.map_id] || 0) + 1;
    const best = f.maps.slice().sort((a, b) => (count[b.id] || 0) - (count[a.id] || 0))[0];
    S.selected = best ? best.id : null;
  }
  const ids = f.maps.map((m) => m.id).join('\n');
  if (mapSelect.dataset.ids !== ids) {
    mapSelect.dataset.ids = ids;
    mapSelect.innerHTML = f.maps.map((m) => `<option>${esc(m.id)}</option>`).join('');
  }
  if (S.selected !== null && mapSelect.value !== S.selected) mapSelect.value = S.selected;
}

function onFrame(f) {
  S.frame = f;
  S.frames++;
  S.arrivals.push(performance.now());
  while (S.arrivals.length > 2 && S.arrivals[S.arrivals.length - 1] - S.arrivals[0] > 3000) S.arrivals.shift();
  for (const [id, d] of Object.entries(f.details)) S.details[id] = d;
  const live = new Set(f.robots.map((r) => r.id));
  for (const id of Object.keys(S.details)) if (!live.has(id)) delete S.details[id];
  syncMaps(f);
  draw();
  tables(f);
}

function connect() {
  const es = new EventSource('/events');
  const conn = document.getElementById('conn');
  es.onopen = () => { conn.textContent = 'live'; conn.className = 'ok'; };
  es.onerror = () => { conn.textContent = 'reconnecting'; conn.className = 'bad'; };
  es.onmessage = (e) => {
    let f;
    try { f = JSON.parse(e.data); } catch (_) { return; }
    if (f && Array.isArray(f.robots)) onFrame(f);
  };
}

// Pan and zoom.
let drag = null;
canvas.addEventListener('mousedown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.classList.add('dragging'); });
window.addEventListener('mouseup', () => { drag = null; canvas.classList.remove('dragging'); });
window.addEventListener('mousemove', (e) => {
  if (!drag) return;
  const v = { ...view() };
  v.cx -= (e.clientX - drag.x) / v.scale;
  v.cy += (e.clientY - drag.y) / v.scale;
  drag = { x: e.clientX, y: e.clientY };
  S.user = v;
  requestAnimationFrame(draw);
});
canvas.addEventListener('wheel', (e) => {
  e.preventDefault();
  const v = { ...view() };
  const r = canvas.getBoundingClientRect();
  const mx = e.clientX - r.left, my = e.clientY - r.top;
  const wx = v.cx + (mx - S.W / 2) / v.scale, wy = v.cy - (my - S.H / 2) / v.scale;
  const k = Math.pow(1.0015, -e.deltaY);
  v.scale = Math.min(2000, Math.max(0.05, v.scale * k));
  v.cx = wx - (mx - S.W / 2) / v.scale;
  v.cy = wy + (my - S.H / 2) / v.scale;
  S.user = v;
  requestAnimationFrame(draw);
}, { passive: false });
canvas.addEventListener('dblclick', () => { S.user = null; draw(); });
document.getElementById('fit').addEventListener('click', () => { S.user = null; draw(); });
mapSelect.addEventListener('change', () => { S.selected = mapSelect.value; S.user = null; draw(); });
window.addEventListener('resize', () => { resize(); draw(); });

// Holding the load event back, for headless browsers (--dump-dom, --screenshot act on load):
//   ?hold=N         for N ms of live updates;
//   ?ready=R[,K]    until the map is drawn with R robot markers, K of them with a Replan
//                   (at most ?hold ms, default 20000).
function startHold() {
  const ms = Number(params.get('hold')) || (params.get('ready') ? 20000 : 0);
  if (!(ms > 0)) return;
  const token = Math.random().toString(36).slice(2, 12);
  const img = new Image();
  img.onload = img.onerror = () => { S.hold = null; };
  img.src = '/api/hold?ms=' + Math.round(ms) + '&token=' + token;
  document.body.appendChild(img);
  const [r, k] = (params.get('ready') || '').split(',').map(Number);
  S.hold = params.get('ready') ? { token, robots: r || 0, replans: k || 0, asked: false } : null;
}

function checkReady(mapDrawn, markers) {
  const h = S.hold;
  if (!h || h.asked || !mapDrawn) return;
  if (markers.length < h.robots || markers.filter((m) => m.rp).length < h.replans) return;
  h.asked = true;
  if (S.frame) tables(S.frame, true);
  const ask = () => fetch('/api/release?token=' + h.token).then((r) => {
    if (r.status === 404 && S.hold === h) setTimeout(ask, 100); // the hold is not in yet
  }).catch(() => {});
  ask();
}

S.hold = null;
resize();
draw();
connect();
startHold();
