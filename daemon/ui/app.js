// motionmap web UI: the motion map with cluster icons, a multi-view posture preview on hover,
// an ordered key sequence built by clicking, threshold widening, results with animated
// stick-figure previews and BVH downloads, and a take's trajectory over the map.
// Plain modern JS, no framework; everything comes from the daemon's /api (see http.rs).
// The map opens on the overview level of the clusters (levels.js) and zooms into regions.

import { levelsOf, levelName, regionView, inView, inZoom, mainPostures, zoomLevel } from '/levels.js';

const RESULTS_PAGE = 20;
const FILES_PAGE = 25;
const STATUS_EVERY_MS = 4000;
// Key colours (Okabe–Ito, readable for colour-blind people), in key order.
const KEY_COLOURS = ['#0072B2', '#D55E00', '#009E73', '#CC79A7', '#E69F00', '#56B4E9', '#F0E442', '#000000'];
const LEFT_COLOUR = '#0072B2';
const RIGHT_COLOUR = '#E67300';
const TRUNK_COLOUR = '#38383f';

const $ = (id) => document.getElementById(id);

const state = {
  map: null, // /api/map reply
  generation: 0, // of the loaded map
  cell: 32, // pixels per node
  levels: null, // levelsOf(map): the daemon's cluster levels, then single nodes
  level: 0, // shown level, 0 the overview
  view: null, // shown part of the grid, in nodes: {x0, y0, w, h}
  keys: [],
  threshold: 0,
  steps: 0,
  search: null, // last /api/search (or /api/like) reply
  like: null, // {file, start, end}: query by example clip instead of the keys (issue 13)
  resultsOffset: 0,
  searchSeq: 0,
  hover: -1,
  files: { offset: 0, filter: '', total: 0, seq: 0 },
  trajectory: null, // {file, runs, highlight}
  mapLoading: null,
};

// ---------------------------------------------------------------------------------------
// API.

async function api(path, params = {}) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== '') q.set(k, String(v));
  }
  const url = q.toString() ? `${path}?${q}` : path;
  const r = await fetch(url);
  if (!r.ok) {
    let message = `${r.status} ${r.statusText}`;
    try {
      message = (await r.json()).error || message;
    } catch { /* not JSON */ }
    const e = new Error(message);
    e.status = r.status;
    throw e;
  }
  return r.json();
}

function iconUrl(node, view, size) {
  return `/api/icon/${node}.png?view=${view}&size=${size}&generation=${state.generation}`;
}

function exportUrl(seg) {
  const q = new URLSearchParams({ file: seg.file, start: seg.start, end: seg.end });
  return `/api/export?${q}`;
}

let errorTimer = 0;
function showError(message) {
  const el = $('error');
  el.textContent = message;
  el.hidden = false;
  clearTimeout(errorTimer);
  errorTimer = setTimeout(() => { el.hidden = true; }, 8000);
}

function fmt(n) {
  return Number(n).toLocaleString('en-US');
}

// ---------------------------------------------------------------------------------------
// Status and generations.

// Issue 16: an unavailable archive folder or a failing index database, said in the status
// line (with the reason as its tooltip); the index keeps serving meanwhile.
function showArchiveState(s, parts) {
  const el = $('status');
  const problems = [];
  if (s.archive_state === 'unavailable') {
    parts.unshift('archive folder unavailable (serving the index as it was)');
    problems.push(s.archive_error || 'archive folder unavailable');
  }
  if (s.store_error) {
    parts.unshift('index database error');
    problems.push(s.store_error);
  }
  el.classList.toggle('status-problem', problems.length > 0);
  el.title = problems.join('\n');
  el.dataset.archiveState = s.archive_state || 'ok';
}

async function pollStatus() {
  try {
    const s = await api('/api/status');
    const parts = [
      `${fmt(s.files_indexed)} takes`,
      `${fmt(s.frames)} frames`,
      `${fmt(s.samples)} samples`,
    ];
    if (s.files_pending) parts.push(`${fmt(s.files_pending)} pending`);
    if (s.files_failed) parts.push(`${fmt(s.files_failed)} failed`);
    if (s.generation) parts.push(`generation ${s.generation}`);
    if (s.staleness) parts.push(`${fmt(s.staleness)} new samples since training`);
    if (s.training) parts.push('training…');
    showArchiveState(s, parts);
    $('status').textContent = parts.join(' · ');
    showProgress(s);
    if (s.generation && !state.map) {
      state.mapLoading = state.mapLoading || loadMap().finally(() => { state.mapLoading = null; });
      await state.mapLoading;
    } else if (s.generation && s.generation !== state.generation) {
      $('banner-text').textContent = `A new map (generation ${s.generation}) is ready; keys belong to generation ${state.generation}.`;
      $('banner').hidden = false;
    }
  } catch (e) {
    $('status').textContent = `daemon unreachable: ${e.message}`;
  }
}

// The bar of a running scan (takes looked at of those found) or retrain (epochs), from
// the status's `scan` and `retrain` parts; hidden when neither runs.
function showProgress(s) {
  const part = s.retrain || s.scan;
  const box = $('progress');
  if (!part) {
    box.hidden = true;
    return;
  }
  const what = s.retrain ? 'epochs' : 'takes';
  const bar = $('progress-bar');
  if (part.total > 0) {
    bar.max = part.total;
    bar.value = part.done;
    $('progress-label').textContent = `${part.stage} ${fmt(part.done)}/${fmt(part.total)} ${what}`;
  } else {
    bar.removeAttribute('value');
    $('progress-label').textContent = part.stage;
  }
  box.hidden = false;
}

// ---------------------------------------------------------------------------------------
// The map.

function labelColour(label, count, maxCount) {
  const hue = (label * 137.508) % 360;
  const depth = maxCount > 0 ? Math.log1p(count) / Math.log1p(maxCount) : 0;
  return `hsl(${hue.toFixed(1)} 45% ${(95 - 13 * depth).toFixed(1)}%)`;
}

function nodeXY(node) {
  const nx = state.map.grid.nx;
  return [node % nx, Math.floor(node / nx)];
}

function nodeCentre(node) {
  const [x, y] = nodeXY(node);
  return [(x + 0.5) * state.cell, (y + 0.5) * state.cell];
}

function sizeCanvas(canvas, w, h) {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(h * dpr);
  canvas.style.width = `${w}px`;
  canvas.style.height = `${h}px`;
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return ctx;
}

async function loadMap() {
  const m = await api('/api/map');
  state.map = m;
  state.levels = levelsOf(m);
  state.level = 0;
  state.view = { x0: 0, y0: 0, w: m.grid.nx, h: m.grid.ny };
  state.zoom = null;
  state.generation = m.generation;
  state.keys = [];
  state.threshold = 0;
  state.steps = 0;
  state.search = null;
  state.trajectory = null;
  state.hover = -1;
  $('banner').hidden = true;
  $('map-wait').hidden = true;
  layout();
  $('step-info').textContent = `step ${m.t_step.toPrecision(3)} = half the median neighbour distance (${m.neighbour_distance.toPrecision(3)})`;
  renderKeys();
  renderThreshold();
  renderResults();
  drawOverlay();
  $('map').dataset.ready = '1';
  loadFiles();
}

/// Sizes and draws the map for the current level and view.
function layout() {
  const m = state.map;
  const { nx, ny } = m.grid;
  const v = state.view;
  const full = v.w === nx && v.h === ny;
  const width = $('map').parentElement.clientWidth - 2;
  state.cell = Math.max(10, Math.min(full ? 64 : 112, Math.floor(Math.min(width, 760) / Math.max(v.w, v.h))));
  const w = v.w * state.cell;
  const h = v.h * state.cell;
  const el = $('map');
  el.style.width = `${w}px`;
  el.style.height = `${h}px`;
  const level = state.levels[state.level];
  Object.assign(el.dataset, {
    nx, ny, cell: state.cell, generation: m.generation, level: state.level,
    levels: state.levels.length, clusters: level.clusters, view: `${v.x0},${v.y0},${v.w},${v.h}`,
    zoom: state.zoom ? `${state.zoom.level}:${state.zoom.label}` : '',
  });
  drawBase(w, h);
  placeIcons();
  sizeCanvas($('map-overlay'), w, h);
  const paper = state.levels[state.levels.length - 2];
  $('map-meta').textContent = `${nx}×${ny} nodes · ${paper.clusters} clusters (paper's) · generation ${m.generation}`;
  renderLevels();
  drawOverlay();
}

/// The level bar: one button per level, the shown one pressed; "whole map" when zoomed.
function renderLevels() {
  const bar = $('levels');
  bar.replaceChildren();
  state.levels.forEach((l, i) => {
    const b = document.createElement('button');
    b.type = 'button';
    b.className = 'small level';
    b.dataset.level = i;
    b.textContent = levelName(state.levels, i);
    b.title = l.nodes ? 'every node is its own region' : `${l.clusters} clusters`;
    b.setAttribute('aria-pressed', String(i === state.level));
    b.addEventListener('click', () => { state.level = i; layout(); });
    bar.append(b);
  });
  const { nx, ny } = state.map.grid;
  const v = state.view;
  const zoomed = v.w !== nx || v.h !== ny;
  const out = document.createElement('button');
  out.type = 'button';
  out.id = 'zoom-out';
  out.className = 'small';
  out.textContent = '⤢ whole map';
  out.disabled = !zoomed;
  out.addEventListener('click', () => zoomOut());
  bar.append(out);
}

/// Zooms into region `label` of the shown level: its part of the map, at the first finer
/// level that splits it (levels.js zoomLevel).
function zoomInto(label) {
  const level = state.levels[state.level];
  state.view = regionView(state.map, level, label);
  // The region zoomed into stays outlined, the rest of the view dimmed.
  state.zoom = { level: state.level, label };
  state.level = zoomLevel(state.levels, state.level, label);
  layout();
}

function zoomOut() {
  const { nx, ny } = state.map.grid;
  state.view = { x0: 0, y0: 0, w: nx, h: ny };
  // Back to the level zoomed from, or one level coarser when not zoomed.
  state.level = state.zoom ? state.zoom.level : Math.max(0, state.level - 1);
  state.zoom = null;
  layout();
}

function drawBase(w, h) {
  const m = state.map;
  const { nx, ny } = m.grid;
  const c = state.cell;
  const ctx = sizeCanvas($('map-base'), w, h);
  viewTransform(ctx);
  const level = state.levels[state.level];
  const labels = level.labels;
  const maxCount = Math.max(0, ...m.frame_counts);
  for (let y = 0; y < ny; y++) {
    for (let x = 0; x < nx; x++) {
      const n = y * nx + x;
      // Single nodes are tinted by their paper's cluster.
      const l = level.nodes ? state.levels[state.levels.length - 2].labels[n] : labels[n];
      ctx.fillStyle = labelColour(l, m.frame_counts[n], maxCount);
      ctx.fillRect(x * c, y * c, c, c);
    }
  }
  // Faint cell grid.
  ctx.strokeStyle = 'rgba(0,0,0,0.06)';
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let x = 1; x < nx; x++) { ctx.moveTo(x * c + 0.5, 0); ctx.lineTo(x * c + 0.5, ny * c); }
  for (let y = 1; y < ny; y++) { ctx.moveTo(0, y * c + 0.5); ctx.lineTo(nx * c, y * c + 0.5); }
  ctx.stroke();
  // Ridge (border) nodes of the paper's clustering, on its own level: a small grey dot.
  ctx.fillStyle = 'rgba(60,60,70,0.35)';
  for (let n = 0; n < nx * ny; n++) {
    if (state.level !== state.levels.length - 2 || !m.borders[n]) continue;
    const [cx, cy] = nodeCentre(n);
    ctx.beginPath();
    ctx.arc(cx, cy, Math.max(1.5, c * 0.07), 0, 2 * Math.PI);
    ctx.fill();
  }
  // Thick lines between 4-neighbours of different clusters.
  ctx.strokeStyle = '#2a2a2e';
  ctx.lineWidth = Math.max(1.5, c / 14);
  ctx.lineCap = 'square';
  ctx.beginPath();
  for (let y = 0; y < ny; y++) {
    for (let x = 0; x < nx; x++) {
      const n = y * nx + x;
      if (x + 1 < nx && labels[n] !== labels[n + 1]) {
        ctx.moveTo((x + 1) * c, y * c);
        ctx.lineTo((x + 1) * c, (y + 1) * c);
      }
      if (y + 1 < ny && labels[n] !== labels[n + nx]) {
        ctx.moveTo(x * c, (y + 1) * c);
        ctx.lineTo((x + 1) * c, (y + 1) * c);
      }
    }
  }
  ctx.stroke();
  if (state.zoom) drawZoomed(ctx);
  ctx.setTransform(window.devicePixelRatio || 1, 0, 0, window.devicePixelRatio || 1, 0, 0);
  ctx.strokeStyle = '#2a2a2e';
  ctx.lineWidth = 1;
  ctx.strokeRect(0.5, 0.5, w - 1, h - 1);
}

/// The region zoomed into: the nodes outside it washed grey, its outline drawn thick in
/// the accent colour, so it reads as the subject of the view.
function drawZoomed(ctx) {
  const { nx, ny } = state.map.grid;
  const c = state.cell;
  const inside = (x, y) => x >= 0 && y >= 0 && x < nx && y < ny
    && inZoom(state.levels, state.zoom, y * nx + x);
  ctx.fillStyle = 'rgba(235,235,238,0.72)';
  for (let y = 0; y < ny; y++) {
    for (let x = 0; x < nx; x++) {
      if (!inside(x, y)) ctx.fillRect(x * c, y * c, c, c);
    }
  }
  ctx.strokeStyle = '#d9480f';
  ctx.lineWidth = Math.max(3, c / 8);
  ctx.lineCap = 'round';
  ctx.beginPath();
  for (let y = 0; y < ny; y++) {
    for (let x = 0; x < nx; x++) {
      if (!inside(x, y)) continue;
      if (!inside(x - 1, y)) { ctx.moveTo(x * c, y * c); ctx.lineTo(x * c, (y + 1) * c); }
      if (!inside(x + 1, y)) { ctx.moveTo((x + 1) * c, y * c); ctx.lineTo((x + 1) * c, (y + 1) * c); }
      if (!inside(x, y - 1)) { ctx.moveTo(x * c, y * c); ctx.lineTo((x + 1) * c, y * c); }
      if (!inside(x, y + 1)) { ctx.moveTo(x * c, (y + 1) * c); ctx.lineTo((x + 1) * c, (y + 1) * c); }
    }
  }
  ctx.stroke();
}

/// Shifts a canvas (already scaled for the device) so that grid-space drawing lands in view.
function viewTransform(ctx) {
  const dpr = window.devicePixelRatio || 1;
  const v = state.view;
  ctx.setTransform(dpr, 0, 0, dpr, -v.x0 * state.cell * dpr, -v.y0 * state.cell * dpr);
}

/**
 * Half-sizes (px) of the cluster icons so that no two overlap: largest clusters first, each as
 * big as allowed up to `maxHalf`. Two icon nodes d px apart (the larger of the x and y
 * distances) need h_i + h_j <= d; an icon placed early leaves every later one at least half of
 * their distance, so each keeps at least half a cell (icon nodes are distinct nodes), and no
 * icon reaches past the map's edge. `gap` px stay free between neighbours.
 */
function iconHalfSizes(centres, sizes, width, height, maxHalf, gap) {
  const order = centres.map((_, i) => i).sort((a, b) => sizes[b] - sizes[a] || a - b);
  const half = new Array(centres.length).fill(null);
  for (const i of order) {
    const [x, y] = centres[i];
    let h = Math.min(Array.isArray(maxHalf) ? maxHalf[i] : maxHalf, x, y, width - x, height - y);
    for (let j = 0; j < centres.length; j++) {
      if (j === i) continue;
      const d = Math.max(Math.abs(centres[j][0] - x), Math.abs(centres[j][1] - y));
      h = Math.min(h, half[j] === null ? d / 2 : d - half[j] - gap);
    }
    half[i] = Math.max(1, Math.floor(h - gap / 2));
  }
  return half;
}

// Icons of more than this many regions in view are not drawn (zoom in to see them).
const MAX_ICONS = 900;

function placeIcons() {
  const box = $('icons');
  box.replaceChildren();
  const c = state.cell;
  const v = state.view;
  const level = state.levels[state.level];
  const shown = [];
  level.icons.forEach((node, label) => {
    if (inView(state.map, v, node) && inZoom(state.levels, state.zoom, node)) shown.push(label);
  });
  $('map').dataset.icons = shown.length > MAX_ICONS ? 0 : shown.length;
  $('map-note').textContent = shown.length > MAX_ICONS
    ? `${fmt(shown.length)} nodes in view: zoom into a region to see their postures` : '';
  if (shown.length > MAX_ICONS) return;
  const ox = v.x0 * c;
  const oy = v.y0 * c;
  const centres = shown.map((l) => {
    const [x, y] = nodeCentre(level.icons[l]);
    return [x - ox, y - oy];
  });
  const sizes = shown.map((l) => level.stats[l].nodes);
  // A region's icon may grow with the region (about half its side), from 14 px to 96 px.
  // and stays inside its region where the region has room for it (levels.js roomOf); in
  // a narrow region it still gets 44 px, readable, if no other icon is in the way.
  const maxHalf = shown.map((l, i) => {
    const grow = Math.round(c * Math.max(0.7, 0.5 * Math.sqrt(sizes[i])));
    const fits = level.room ? Math.max(22, Math.floor(c * (level.room[level.icons[l]] + 0.5))) : grow;
    return Math.min(96, Math.max(14, Math.min(grow, fits)));
  });
  const half = iconHalfSizes(centres, sizes, v.w * c, v.h * c, maxHalf, 2);
  shown.forEach((label, i) => {
    const node = level.icons[label];
    const [cx, cy] = centres[i];
    const size = 2 * half[i];
    const img = document.createElement('img');
    img.className = 'icon';
    img.loading = 'lazy';
    img.decoding = 'async';
    img.width = size;
    img.height = size;
    img.src = iconUrl(node, 'front', size > 96 ? 192 : 96);
    img.alt = `cluster ${label} (node ${node})`;
    img.title = level.nodes ? `node ${node}`
      : `cluster ${label} of ${level.clusters}: icon node ${node}, ${level.stats[label].nodes} nodes`;
    img.dataset.node = node;
    img.dataset.label = label;
    // Centred on the icon node (iconHalfSizes keeps it inside the map).
    img.style.left = `${Math.round(cx - half[i])}px`;
    img.style.top = `${Math.round(cy - half[i])}px`;
    box.append(img);
    // Regions of more than one node can be zoomed into.
    if (!level.nodes && level.stats[label].nodes > 1 && size >= 20) {
      const zoom = document.createElement('button');
      zoom.type = 'button';
      zoom.className = 'zoom';
      zoom.textContent = '+';
      zoom.title = `zoom into cluster ${label}`;
      zoom.setAttribute('aria-label', `zoom into cluster ${label}`);
      zoom.dataset.label = label;
      zoom.style.left = `${Math.round(cx + half[i] - 16)}px`;
      zoom.style.top = `${Math.round(cy - half[i])}px`;
      zoom.addEventListener('click', (e) => {
        e.stopPropagation();
        zoomInto(label);
      });
      box.append(zoom);
    }
  });
}

function collapsedKeys() {
  return state.keys.filter((k, i) => i === 0 || k !== state.keys[i - 1]);
}

function drawOverlay() {
  if (!state.map) return;
  const { nx, ny } = state.map.grid;
  const c = state.cell;
  const canvas = $('map-overlay');
  const ctx = canvas.getContext('2d');
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  viewTransform(ctx);
  // Expanded node sets of the keys (from the search reply), one colour per key.
  const expanded = state.search ? state.search.expanded : [];
  let shaded = 0;
  expanded.forEach((nodes, i) => {
    const colour = KEY_COLOURS[i % KEY_COLOURS.length];
    const inside = new Set(nodes);
    ctx.fillStyle = colour;
    ctx.globalAlpha = 0.3;
    for (const n of nodes) {
      const [x, y] = nodeXY(n);
      ctx.fillRect(x * c, y * c, c, c);
      shaded++;
    }
    // Outline the region: the edges between shaded and unshaded cells.
    ctx.globalAlpha = 0.95;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2.5;
    ctx.lineCap = 'round';
    ctx.beginPath();
    const o = 1.25 + 2.5 * i; // inset, so that regions of several keys stay apart
    const inset = Math.min(o, c / 4);
    for (const n of nodes) {
      const [x, y] = nodeXY(n);
      const x0 = x * c + inset;
      const y0 = y * c + inset;
      const x1 = (x + 1) * c - inset;
      const y1 = (y + 1) * c - inset;
      if (x === 0 || !inside.has(n - 1)) { ctx.moveTo(x0, y * c); ctx.lineTo(x0, (y + 1) * c); }
      if (x === nx - 1 || !inside.has(n + 1)) { ctx.moveTo(x1, y * c); ctx.lineTo(x1, (y + 1) * c); }
      if (y === 0 || !inside.has(n - nx)) { ctx.moveTo(x * c, y0); ctx.lineTo((x + 1) * c, y0); }
      if (y === ny - 1 || !inside.has(n + nx)) { ctx.moveTo(x * c, y1); ctx.lineTo((x + 1) * c, y1); }
    }
    ctx.stroke();
    ctx.globalAlpha = 1;
  });
  $('map').dataset.shaded = shaded;
  drawTrajectory(ctx);
  // Key badges: the order of the sequence.
  const keys = collapsedKeys();
  keys.forEach((k, i) => {
    // In the cell's top-left corner, so that an icon under it stays visible.
    const [x, y] = nodeXY(k);
    const r = Math.max(7, Math.min(12, c * 0.3));
    const cx = x * c + Math.min(r + 1, c / 2);
    const cy = y * c + Math.min(r + 1, c / 2);
    ctx.beginPath();
    ctx.arc(cx, cy, r, 0, 2 * Math.PI);
    ctx.fillStyle = KEY_COLOURS[i % KEY_COLOURS.length];
    ctx.fill();
    ctx.lineWidth = 2;
    ctx.strokeStyle = '#fff';
    ctx.stroke();
    ctx.fillStyle = '#fff';
    ctx.font = `600 ${Math.round(r * 1.15)}px system-ui, sans-serif`;
    ctx.textAlign = 'center';
    ctx.textBaseline = 'middle';
    ctx.fillText(String(i + 1), cx, cy + 0.5);
  });
  if (state.hover >= 0) {
    const [x, y] = nodeXY(state.hover);
    ctx.strokeStyle = '#111';
    ctx.lineWidth = 2;
    ctx.strokeRect(x * c + 1, y * c + 1, c - 2, c - 2);
  }
}

function trackColour(t) {
  // Deep blue → purple → orange, like the server's trajectory pictures.
  const stops = [[13, 8, 135], [126, 3, 168], [204, 71, 120], [248, 140, 51]];
  const f = Math.min(0.9999, Math.max(0, t)) * (stops.length - 1);
  const i = Math.floor(f);
  const a = stops[i];
  const b = stops[i + 1];
  const u = f - i;
  return `rgb(${a.map((v, k) => Math.round(v + (b[k] - v) * u)).join(',')})`;
}

function drawTrajectory(ctx) {
  const t = state.trajectory;
  if (!t || !t.runs.length) return;
  const c = state.cell;
  const pts = t.runs.map(([node, first, last]) => ({ xy: nodeCentre(node), first, last }));
  const frames = Math.max(1, t.frames - 1);
  ctx.lineCap = 'round';
  ctx.lineJoin = 'round';
  ctx.strokeStyle = 'rgba(255,255,255,0.75)';
  ctx.lineWidth = Math.max(2, c / 20) + 2.5;
  ctx.beginPath();
  pts.forEach((p, i) => (i ? ctx.lineTo(...p.xy) : ctx.moveTo(...p.xy)));
  ctx.stroke();
  ctx.lineWidth = Math.max(2, c / 20);
  for (let i = 1; i < pts.length; i++) {
    const inside = t.highlight && pts[i].first <= t.highlight[1] && pts[i - 1].last >= t.highlight[0];
    ctx.strokeStyle = trackColour(pts[i].first / frames);
    ctx.globalAlpha = t.highlight && !inside ? 0.35 : 1;
    ctx.beginPath();
    ctx.moveTo(...pts[i - 1].xy);
    ctx.lineTo(...pts[i].xy);
    ctx.stroke();
  }
  ctx.globalAlpha = 1;
  const r = Math.max(5, c * 0.22);
  const [sx, sy] = pts[0].xy;
  ctx.lineWidth = 3;
  ctx.strokeStyle = trackColour(0);
  ctx.beginPath();
  ctx.arc(sx, sy, r, 0, 2 * Math.PI);
  ctx.stroke();
  const [ex, ey] = pts[pts.length - 1].xy;
  ctx.fillStyle = trackColour(1);
  ctx.fillRect(ex - r * 0.8, ey - r * 0.8, r * 1.6, r * 1.6);
}

// The node under the pointer, also under an icon (a large icon covers many nodes, and any
// node can be a key).
function nodeAt(event) {
  const el = $('map');
  const rect = el.getBoundingClientRect();
  const x = Math.floor((event.clientX - rect.left) / state.cell) + state.view.x0;
  const y = Math.floor((event.clientY - rect.top) / state.cell) + state.view.y0;
  const { nx, ny } = state.map.grid;
  if (x < 0 || y < 0 || x >= nx || y >= ny) return -1;
  return y * nx + x;
}

function onHover(event) {
  if (!state.map) return;
  const node = nodeAt(event);
  if (node < 0 || node === state.hover) return;
  state.hover = node;
  showPreview(node);
  drawOverlay();
}

function showPreview(node) {
  const m = state.map;
  const [x, y] = nodeXY(node);
  $('preview').dataset.node = node;
  $('preview-node').textContent =
    `node ${node} (x ${x}, y ${y}) · cluster ${m.labels[node]} · ${fmt(m.frame_counts[node])} frames`;
  showRegion(node);
  for (const view of ['front', 'side', 'top']) {
    const img = $(`view-${view}`);
    img.src = iconUrl(node, view, 128);
    img.alt = `node ${node} from the ${view}`;
    img.dataset.node = node;
  }
}

/// The hovered node's region at the shown level and its main postures, as a strip.
function showRegion(node) {
  const level = state.levels[state.level];
  const label = level.labels[node];
  const strip = $('region-strip');
  if (strip.dataset.level === String(state.level) && strip.dataset.label === String(label)) return;
  strip.dataset.level = state.level;
  strip.dataset.label = label;
  strip.replaceChildren();
  if (level.nodes) {
    $('region-info').textContent = '';
    strip.dataset.nodes = '';
    return;
  }
  const st = level.stats[label];
  const postures = mainPostures(state.map, state.levels, state.level, label);
  strip.dataset.nodes = postures.join(',');
  $('region-info').textContent =
    `region ${label} of ${level.clusters} · ${fmt(st.nodes)} nodes · ${fmt(st.frames)} frames · main postures:`;
  for (const p of postures) {
    const img = document.createElement('img');
    img.src = iconUrl(p, 'front', 96);
    img.width = 48;
    img.height = 48;
    img.alt = `node ${p}`;
    img.title = `node ${p}: click to add it as a key`;
    img.dataset.node = p;
    img.addEventListener('click', () => addKey(p));
    strip.append(img);
  }
}

// ---------------------------------------------------------------------------------------
// Keys, threshold and search.

function addKey(node) {
  if (state.keys.length >= 64) {
    showError('at most 64 keys');
    return;
  }
  state.keys.push(node);
  keysChanged();
}

function keysChanged() {
  state.like = null; // the keys are the query again
  state.resultsOffset = 0;
  renderKeys();
  runSearch();
}

function renderKeys() {
  const list = $('keys');
  list.replaceChildren();
  if (!state.keys.length) {
    const li = document.createElement('li');
    li.className = 'empty';
    li.textContent = 'No keys yet: click nodes on the map.';
    list.append(li);
    return;
  }
  // Colours follow the collapsed sequence (a repeated key is one key).
  let colourIndex = -1;
  state.keys.forEach((node, i) => {
    if (i === 0 || node !== state.keys[i - 1]) colourIndex++;
    const li = document.createElement('li');
    li.className = 'chip';
    li.dataset.node = node;
    li.style.borderColor = KEY_COLOURS[colourIndex % KEY_COLOURS.length];
    const img = document.createElement('img');
    img.src = iconUrl(node, 'front', 96);
    img.alt = '';
    img.width = 32;
    img.height = 32;
    const label = document.createElement('span');
    label.textContent = `${i + 1}. node ${node}`;
    const remove = document.createElement('button');
    remove.type = 'button';
    remove.className = 'remove';
    remove.textContent = '×';
    remove.title = `remove key ${i + 1}`;
    remove.setAttribute('aria-label', `remove key ${i + 1} (node ${node})`);
    remove.addEventListener('click', () => {
      state.keys.splice(i, 1);
      keysChanged();
    });
    li.append(img, label, remove);
    list.append(li);
  });
}

function renderThreshold() {
  const out = $('threshold');
  out.textContent = state.steps ? `${state.threshold.toPrecision(3)} (${state.steps} step${state.steps > 1 ? 's' : ''})` : '0';
  out.dataset.value = String(state.threshold);
}

function maxFrames() {
  const v = Number($('max-frames').value);
  return Number.isFinite(v) && v > 0 ? Math.floor(v) : 0;
}

/** The narrowing globs of the "takes" box (comma separated), as the API's `files`. */
function searchFiles() {
  return $('search-files').value.split(',').map((g) => g.trim()).filter(Boolean).join(',');
}

async function runSearch() {
  const seq = ++state.searchSeq;
  const panel = $('results');
  renderLike();
  if (!state.keys.length && !state.like) {
    state.search = null;
    panel.dataset.state = 'idle';
    renderResults();
    drawOverlay();
    return;
  }
  panel.dataset.state = 'loading';
  try {
    const common = {
      generation: state.generation,
      offset: state.resultsOffset,
      limit: RESULTS_PAGE,
      order: $('order').value,
      files: searchFiles() || undefined,
    };
    const r = state.like
      ? await api('/api/like', { ...state.like, ...common })
      : await api('/api/search', {
        keys: state.keys.join(','),
        threshold: state.threshold,
        max_frames: maxFrames() || undefined,
        mirror: $('mirror').checked || undefined,
        ...common,
      });
    if (seq !== state.searchSeq) return;
    state.search = r;
    panel.dataset.threshold = String(state.threshold);
    panel.dataset.keys = state.like ? '' : state.keys.join(',');
    panel.dataset.like = state.like ? `${state.like.file}#${state.like.start}-${state.like.end}` : '';
    // What the answer was asked with, for scripts and tests waiting on a change.
    panel.dataset.order = common.order;
    panel.dataset.narrow = common.files || '';
    panel.dataset.mirror = !state.like && $('mirror').checked ? '1' : '';
    panel.dataset.total = r.total;
    panel.dataset.files = r.files;
    renderResults();
    drawOverlay();
    panel.dataset.state = 'ready';
  } catch (e) {
    if (seq !== state.searchSeq) return;
    panel.dataset.state = 'error';
    showError(`search: ${e.message}`);
  }
}

/** Query by example clip: segments like frames start..end of file, best first. */
function findSimilar(file, start, end) {
  state.like = { file, start, end };
  state.resultsOffset = 0;
  runSearch();
}

function renderLike() {
  const info = $('like-info');
  info.replaceChildren();
  info.hidden = !state.like;
  if (!state.like) return;
  const { file, start, end } = state.like;
  const clear = document.createElement('button');
  clear.type = 'button';
  clear.className = 'small';
  clear.textContent = 'Back to the keys';
  clear.addEventListener('click', () => {
    state.like = null;
    state.resultsOffset = 0;
    runSearch();
  });
  info.append(`Like ${file}, frames ${start}–${end} `, clear);
}

// ---------------------------------------------------------------------------------------
// Results with animated previews.

const previews = new Set();
const observer = new IntersectionObserver((entries) => {
  for (const e of entries) {
    const p = e.target.preview;
    if (!p) continue;
    p.visible = e.isIntersecting;
    if (p.visible && !p.loading) p.load();
  }
});

function renderResults() {
  const list = $('result-list');
  for (const p of previews) observer.unobserve(p.canvas);
  previews.clear();
  list.replaceChildren();
  const r = state.search;
  $('results-prev').disabled = !r || state.resultsOffset === 0;
  $('results-next').disabled = !r || state.resultsOffset + RESULTS_PAGE >= r.total;
  $('results-prev').parentElement.hidden = !r || r.total <= RESULTS_PAGE;
  if (!r) {
    $('results-summary').textContent = state.keys.length ? '' : 'choose key postures';
    $('results-page').textContent = '';
    return;
  }
  $('results-summary').textContent =
    `Choice: ${fmt(r.files)} file${r.files === 1 ? '' : 's'} · ${fmt(r.total)} segment${r.total === 1 ? '' : 's'}`;
  $('results-page').textContent = r.total
    ? `${fmt(r.offset + 1)}–${fmt(r.offset + r.segments.length)} of ${fmt(r.total)}`
    : '';
  if (!r.segments.length) {
    const li = document.createElement('li');
    li.className = 'empty';
    li.textContent = 'No segment passes through these keys in order. Widen T?';
    list.append(li);
    return;
  }
  r.segments.forEach((seg, i) => {
    const li = document.createElement('li');
    li.className = 'result';
    Object.assign(li.dataset, { file: seg.file, start: seg.start, end: seg.end });
    if (seg.mirrored) li.dataset.mirrored = 'true';
    const canvas = document.createElement('canvas');
    canvas.className = 'anim';
    canvas.width = 96;
    canvas.height = 96;
    canvas.setAttribute('aria-label', `animated preview of ${seg.file} frames ${seg.start}–${seg.end}`);
    const info = document.createElement('div');
    info.className = 'info';
    const name = document.createElement('button');
    name.type = 'button';
    name.className = 'file link';
    name.textContent = `${r.offset + i + 1}. ${seg.file}`;
    name.title = `${seg.file}: show its trajectory with this segment highlighted`;
    name.addEventListener('click', () => showTrajectory(seg.file, [seg.start, seg.end]));
    const frames = document.createElement('div');
    frames.className = 'frames';
    frames.textContent = `frames ${seg.start}–${seg.end} · ${fmt(seg.end - seg.start + 1)} frames`
      + (seg.mirrored ? ' · mirrored' : '');
    const score = document.createElement('span');
    score.className = 'score';
    score.textContent = ` · score ${Number(seg.score).toFixed(3)}`;
    score.title = 'lower is closer';
    frames.append(score);
    li.dataset.score = seg.score;
    li.dataset.rank = r.offset + i + 1;
    const similar = document.createElement('button');
    similar.type = 'button';
    similar.className = 'small similar';
    similar.textContent = 'Find similar';
    similar.title = 'search the archive for segments like this one';
    similar.addEventListener('click', () => findSimilar(seg.file, seg.start, seg.end));
    const link = document.createElement('a');
    link.className = 'bvh';
    link.href = exportUrl(seg);
    link.textContent = 'BVH';
    link.title = 'download this segment as a BVH file';
    link.setAttribute('download', '');
    info.append(name, frames, link, ' ', similar);
    li.append(canvas, info);
    list.append(li);
    const p = new Preview(canvas, seg, frames);
    canvas.preview = p;
    previews.add(p);
    observer.observe(canvas);
  });
}

// Parsed previews of recent segments, so that re-listing (paging, widening T) does not fetch
// and parse the same BVH again.
const figureCache = new Map();
const FIGURE_CACHE_SIZE = 60;

async function segmentFigure(seg, w, h) {
  const key = `${seg.file}#${seg.start}-${seg.end}@${w}x${h}`;
  if (figureCache.has(key)) {
    const f = figureCache.get(key);
    figureCache.delete(key);
    figureCache.set(key, f); // most recent last
    return f;
  }
  const r = await fetch(exportUrl(seg));
  if (!r.ok) throw new Error((await r.json()).error || r.statusText);
  const f = figureOf(parseBvh(await r.text()), w, h);
  figureCache.set(key, f);
  while (figureCache.size > FIGURE_CACHE_SIZE) figureCache.delete(figureCache.keys().next().value);
  return f;
}

class Preview {
  constructor(canvas, seg, label) {
    this.canvas = canvas;
    this.seg = seg;
    this.label = label;
    this.visible = false;
    this.loading = false;
    this.figure = null;
    this.drawn = -1;
    this.t0 = performance.now();
  }

  async load() {
    this.loading = true;
    const ctx = this.canvas.getContext('2d');
    ctx.fillStyle = '#f4f4f1';
    ctx.fillRect(0, 0, 96, 96);
    try {
      const f = await segmentFigure(this.seg, this.canvas.width, this.canvas.height);
      this.figure = f;
      this.canvas.dataset.frames = f.frames;
      this.canvas.dataset.frameTime = f.frameTime;
      this.label.textContent += ` · ${(f.frames * f.frameTime).toFixed(2)} s`;
      this.t0 = performance.now();
      startAnimation();
    } catch (e) {
      ctx.fillStyle = '#a33';
      ctx.font = '11px system-ui, sans-serif';
      ctx.fillText('no preview', 18, 50);
      this.canvas.title = e.message;
    }
  }

  tick(now) {
    const f = this.figure;
    if (!f || !this.visible) return;
    const frame = Math.floor((now - this.t0) / 1000 / f.frameTime) % f.frames;
    if (frame === this.drawn) return;
    this.drawn = frame;
    this.canvas.dataset.frame = frame;
    drawFigure(this.canvas.getContext('2d'), f, frame);
  }
}

let animating = false;
function startAnimation() {
  if (animating) return;
  animating = true;
  const loop = (now) => {
    let live = 0;
    for (const p of previews) {
      if (p.figure) {
        live++;
        p.tick(now);
      }
    }
    if (live) requestAnimationFrame(loop);
    else animating = false;
  };
  requestAnimationFrame(loop);
}

// ---------------------------------------------------------------------------------------
// BVH in the browser: parse, forward kinematics, a stick figure on a canvas.

/** Parses BVH text into {joints: [{name, parent, offset, channels, first, end}], frames, frameTime, data}. */
function parseBvh(text) {
  const all = text.split(/\r\n|\n|\r/);
  const motionLine = all.findIndex((l) => l.trim() === 'MOTION');
  if (motionLine < 0) throw new Error('BVH without MOTION');
  const tokens = all.slice(0, motionLine).join(' ').split(/\s+/).filter(Boolean);
  const joints = [];
  const stack = [];
  let channels = 0;
  let i = tokens[0] === 'HIERARCHY' ? 1 : 0;
  let pending = null;
  while (i < tokens.length) {
    const t = tokens[i++];
    if (t === 'ROOT' || t === 'JOINT') {
      pending = { name: tokens[i++], end: false };
    } else if (t === 'End') {
      i++; // "Site"
      pending = { name: `${joints[stack[stack.length - 1]].name} end`, end: true };
    } else if (t === '{') {
      const j = {
        ...pending,
        parent: stack.length ? stack[stack.length - 1] : -1,
        offset: [0, 0, 0],
        channels: [],
        first: channels,
      };
      joints.push(j);
      stack.push(joints.length - 1);
    } else if (t === '}') {
      stack.pop();
    } else if (t === 'OFFSET') {
      const j = joints[stack[stack.length - 1]];
      j.offset = [Number(tokens[i]), Number(tokens[i + 1]), Number(tokens[i + 2])];
      i += 3;
    } else if (t === 'CHANNELS') {
      const j = joints[stack[stack.length - 1]];
      const n = Number(tokens[i++]);
      j.channels = tokens.slice(i, i + n).map((c) => c.toLowerCase());
      i += n;
      channels += n;
    }
  }
  const lines = all.slice(motionLine + 1);
  let frames = 0;
  let frameTime = 1 / 30;
  let k = 0;
  for (; k < lines.length; k++) {
    const l = lines[k].trim();
    if (!l) continue;
    const fm = l.match(/^Frames:\s*(\d+)/i);
    const tm = l.match(/^Frame\s+Time:\s*([-+0-9.eE]+)/i);
    if (fm) frames = Number(fm[1]);
    else if (tm) frameTime = Number(tm[1]) > 0 ? Number(tm[1]) : 1 / 30;
    else break;
  }
  const data = new Float32Array(frames * channels);
  let f = 0;
  for (; k < lines.length && f < frames; k++) {
    const l = lines[k].trim();
    if (!l) continue;
    const values = l.split(/\s+/);
    for (let c = 0; c < channels; c++) data[f * channels + c] = Number(values[c]);
    f++;
  }
  return { joints, channels, frames: f, frameTime, data };
}

function matMul(a, b) {
  const r = new Array(9);
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) {
      r[i * 3 + j] = a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j];
    }
  }
  return r;
}

function axisRotation(axis, degrees) {
  const r = (degrees * Math.PI) / 180;
  const c = Math.cos(r);
  const s = Math.sin(r);
  if (axis === 0) return [1, 0, 0, 0, c, -s, 0, s, c];
  if (axis === 1) return [c, 0, s, 0, 1, 0, -s, 0, c];
  return [c, -s, 0, s, c, 0, 0, 0, 1];
}

/** World positions (flat [x, y, z] per joint) of a frame, or of the rest pose (frame < 0). */
function worldPositions(bvh, frame) {
  const out = new Float64Array(bvh.joints.length * 3);
  const rots = [];
  bvh.joints.forEach((j, n) => {
    const t = j.offset.slice();
    let r = [1, 0, 0, 0, 1, 0, 0, 0, 1];
    if (frame >= 0) {
      j.channels.forEach((ch, k) => {
        const v = bvh.data[frame * bvh.channels + j.first + k];
        const axis = ch.charCodeAt(0) - 120; // 'x' → 0
        if (ch.endsWith('rotation')) r = matMul(r, axisRotation(axis, v));
        else if (ch.endsWith('position')) t[axis] = v;
      });
    }
    if (j.parent < 0) {
      out.set(t, n * 3);
      rots.push(r);
    } else {
      const pr = rots[j.parent];
      const p = j.parent * 3;
      for (let a = 0; a < 3; a++) {
        out[n * 3 + a] = out[p + a] + pr[a * 3] * t[0] + pr[a * 3 + 1] * t[1] + pr[a * 3 + 2] * t[2];
      }
      rots.push(matMul(pr, r));
    }
  });
  return out;
}

function normalName(name) {
  return name.split(':').pop().toLowerCase().replace(/[^a-z0-9]/g, '');
}

/** The joint of the first matching base name, with side words or letters, like the daemon's aliases. */
function findJoint(bvh, bases, side) {
  const names = bvh.joints.map((j) => (j.end ? '' : normalName(j.name)));
  for (const b of bases) {
    const forms = side === undefined ? [b]
      : side ? [`left${b}`, `${b}l`, `l${b}`, `${b}left`]
        : [`right${b}`, `${b}r`, `r${b}`, `${b}right`];
    for (const f of forms) {
      const i = names.indexOf(f);
      if (i >= 0) return i;
    }
  }
  return -1;
}

/** 'L', 'R' or '' from a joint name: LeftArm, UpperArm_L, thigh_l, LHipJoint, mixamorig:RightHand. */
function sideOf(name) {
  const n = name.split(':').pop();
  const sided = (word, letter) => new RegExp(`^${word}|${word}$`, 'i').test(n)
    || new RegExp(`(^|[_.\\s-])${letter}($|[_.\\s-])`, 'i').test(n)
    || new RegExp(`^${letter.toUpperCase()}[A-Z_]`).test(n);
  if (sided('left', 'l')) return 'L';
  if (sided('right', 'r')) return 'R';
  return '';
}

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const norm = (a) => Math.hypot(a[0], a[1], a[2]);
const point = (pos, j) => [pos[j * 3], pos[j * 3 + 1], pos[j * 3 + 2]];

/** Projects every frame of a take onto a front view that follows the pelvis, fitted to w × h. */
function figureOf(bvh, w, h) {
  const head = findJoint(bvh, ['head']);
  const lAnkle = findJoint(bvh, ['foot', 'ankle'], true);
  const rAnkle = findJoint(bvh, ['foot', 'ankle'], false);
  const lHip = findJoint(bvh, ['upleg', 'upperleg', 'thigh', 'hip'], true);
  const rHip = findJoint(bvh, ['upleg', 'upperleg', 'thigh', 'hip'], false);
  let pelvis = findJoint(bvh, ['hips', 'pelvis', 'hip']);
  if (pelvis < 0) pelvis = 0;
  // Up axis: head above the ankles in the rest pose, else on average over the frames.
  const stand = (pos) => sub(point(pos, head), scale([0, 1, 2].map((a) => pos[lAnkle * 3 + a] + pos[rAnkle * 3 + a]), 0.5));
  const upOf = (v, strict) => {
    const len = norm(v);
    if (!(len > 0)) return null;
    const [axis, comp] = Math.abs(v[1]) >= Math.abs(v[2]) ? [1, v[1]] : [2, v[2]];
    if (strict && Math.abs(comp) < 0.7 * len) return null;
    const u = [0, 0, 0];
    u[axis] = Math.sign(comp);
    return u;
  };
  let up = null;
  if (head >= 0 && lAnkle >= 0 && rAnkle >= 0) {
    up = upOf(stand(worldPositions(bvh, -1)), true);
    if (!up && bvh.frames) {
      const sum = [0, 0, 0];
      const step = Math.max(1, Math.floor(bvh.frames / 32));
      for (let f = 0; f < bvh.frames; f += step) {
        const v = stand(worldPositions(bvh, f));
        const l = norm(v) || 1;
        for (let a = 0; a < 3; a++) sum[a] += v[a] / l;
      }
      up = upOf(sum, false);
    }
  }
  up = up || [0, 1, 0];
  // Screen right: the performer's left (as when facing a person), from the first frame's hips.
  let right = [1, 0, 0];
  if (lHip >= 0 && rHip >= 0 && bvh.frames) {
    const pos = worldPositions(bvh, 0);
    const lr = sub(point(pos, lHip), point(pos, rHip));
    const flat = sub(lr, scale(up, dot(lr, up)));
    if (norm(flat) > 1e-6) right = scale(flat, 1 / norm(flat));
  }
  const n = bvh.joints.length;
  const xy = new Float32Array(bvh.frames * n * 2);
  let minX = Infinity; let maxX = -Infinity; let minY = Infinity; let maxY = -Infinity;
  for (let f = 0; f < bvh.frames; f++) {
    const pos = worldPositions(bvh, f);
    const root = point(pos, pelvis);
    const rootX = dot(root, right);
    for (let j = 0; j < n; j++) {
      const p = point(pos, j);
      const x = dot(p, right) - rootX;
      const y = dot(p, up);
      xy[(f * n + j) * 2] = x;
      xy[(f * n + j) * 2 + 1] = y;
      minX = Math.min(minX, x); maxX = Math.max(maxX, x);
      minY = Math.min(minY, y); maxY = Math.max(maxY, y);
    }
  }
  const span = Math.max(maxX - minX, maxY - minY, 1e-6);
  const s = (0.84 * Math.min(w, h)) / span;
  const midX = 0.5 * (minX + maxX);
  // Bones of the pelvis and what hangs from it: a dummy root above the pelvis is not drawn.
  const drawn = bvh.joints.map(() => false);
  bvh.joints.forEach((j, n) => {
    drawn[n] = n === pelvis || (j.parent >= 0 && drawn[j.parent]);
  });
  const colours = bvh.joints.map((j) => {
    const side = sideOf(j.name.replace(/ end$/, ''));
    return side === 'L' ? LEFT_COLOUR : side === 'R' ? RIGHT_COLOUR : TRUNK_COLOUR;
  });
  return {
    joints: bvh.joints,
    drawn,
    colours,
    head,
    frames: bvh.frames,
    frameTime: bvh.frameTime,
    xy,
    // Screen transform: pelvis-centred horizontally, floor (lowest point) near the bottom.
    sx: (x) => w / 2 + (x - midX) * s,
    sy: (y) => h - 0.08 * h - (y - minY) * s,
    ground: h - 0.08 * h,
    w,
    h,
    s,
  };
}

function drawFigure(ctx, f, frame) {
  ctx.fillStyle = '#fbfbf8';
  ctx.fillRect(0, 0, f.w, f.h);
  ctx.strokeStyle = '#d6d6d0';
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(4, f.ground + 0.5);
  ctx.lineTo(f.w - 4, f.ground + 0.5);
  ctx.stroke();
  const n = f.joints.length;
  const base = frame * n * 2;
  const X = (j) => f.sx(f.xy[base + j * 2]);
  const Y = (j) => f.sy(f.xy[base + j * 2 + 1]);
  ctx.lineCap = 'round';
  ctx.lineWidth = 2.6;
  for (let j = 0; j < n; j++) {
    const p = f.joints[j].parent;
    if (p < 0 || !f.drawn[p]) continue;
    ctx.strokeStyle = f.colours[j];
    ctx.beginPath();
    ctx.moveTo(X(p), Y(p));
    ctx.lineTo(X(j), Y(j));
    ctx.stroke();
  }
  if (f.head >= 0) {
    ctx.fillStyle = TRUNK_COLOUR;
    ctx.beginPath();
    ctx.arc(X(f.head), Y(f.head), Math.max(3, f.h * 0.045), 0, 2 * Math.PI);
    ctx.fill();
  }
}

// ---------------------------------------------------------------------------------------
// Takes and trajectories.

async function loadFiles() {
  const seq = ++state.files.seq;
  try {
    const r = await api('/api/files', {
      offset: state.files.offset,
      limit: FILES_PAGE,
      filter: state.files.filter,
    });
    if (seq !== state.files.seq) return;
    state.files.total = r.total;
    const list = $('file-list');
    list.replaceChildren();
    for (const f of r.files) {
      const li = document.createElement('li');
      const b = document.createElement('button');
      b.type = 'button';
      b.className = `file-item ${f.state}`;
      b.dataset.path = f.path;
      if (state.trajectory && state.trajectory.file === f.path) b.classList.add('active');
      const path = document.createElement('span');
      path.className = 'path';
      path.textContent = f.path;
      const meta = document.createElement('span');
      meta.className = 'meta';
      meta.textContent = f.state === 'indexed'
        ? `${fmt(f.frames)} frames${f.frame_time ? ` · ${(f.frames * f.frame_time).toFixed(1)} s` : ''}`
        : f.state;
      if (f.error) b.title = f.error;
      b.disabled = f.state !== 'indexed';
      b.append(path, meta);
      b.addEventListener('click', () => showTrajectory(f.path));
      li.append(b);
      list.append(li);
    }
    if (!r.files.length) {
      const li = document.createElement('li');
      li.className = 'empty';
      li.textContent = state.files.filter ? 'No take matches.' : 'No takes yet.';
      list.append(li);
    }
    const from = r.total ? state.files.offset + 1 : 0;
    $('files-page').textContent = `${fmt(from)}–${fmt(state.files.offset + r.files.length)} of ${fmt(r.total)}`;
    $('files-total').textContent = `${fmt(r.total)} ${state.files.filter ? 'matching' : 'in the archive'}`;
    $('files-prev').disabled = state.files.offset === 0;
    $('files-next').disabled = state.files.offset + FILES_PAGE >= r.total;
  } catch (e) {
    showError(`takes: ${e.message}`);
  }
}

async function showTrajectory(file, highlight = null) {
  try {
    const t = await api('/api/trajectory', { file, generation: state.generation });
    state.trajectory = { ...t, highlight };
    const el = $('map');
    el.dataset.trajectory = file;
    el.dataset.trajectoryRuns = t.runs.length;
    const info = $('trajectory-info');
    info.replaceChildren();
    info.append(`Trajectory of ${file}: ${fmt(t.frames)} frames through ${fmt(new Set(t.runs.map((r) => r[0])).size)} nodes`);
    if (highlight) info.append(`, frames ${highlight[0]}–${highlight[1]} highlighted`);
    info.append(' · ');
    const png = document.createElement('a');
    png.href = `/api/trajectory.png?${new URLSearchParams({ file, generation: state.generation })}`;
    png.target = '_blank';
    png.textContent = 'virtual-node picture';
    const clear = document.createElement('button');
    clear.type = 'button';
    clear.className = 'small';
    clear.textContent = 'Hide';
    clear.addEventListener('click', () => {
      state.trajectory = null;
      delete el.dataset.trajectory;
      delete el.dataset.trajectoryRuns;
      info.replaceChildren();
      document.querySelectorAll('.file-item.active').forEach((b) => b.classList.remove('active'));
      drawOverlay();
    });
    const similar = document.createElement('button');
    similar.type = 'button';
    similar.className = 'small similar';
    // The highlighted range, or the middle 40 % of the take.
    const [from, to] = highlight
      || [Math.floor(t.frames * 0.3), Math.max(Math.floor(t.frames * 0.3), Math.ceil(t.frames * 0.7) - 1)];
    similar.textContent = 'Find similar';
    similar.title = `search for segments like frames ${from}–${to} of this take`;
    similar.addEventListener('click', () => findSimilar(file, from, to));
    info.append(png, ' ', clear, ' ', similar);
    document.querySelectorAll('.file-item').forEach((b) => b.classList.toggle('active', b.dataset.path === file));
    drawOverlay();
  } catch (e) {
    showError(`trajectory: ${e.message}`);
  }
}

// ---------------------------------------------------------------------------------------
// Wiring.

function debounce(fn, ms) {
  let timer = 0;
  return (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => fn(...args), ms);
  };
}

function wire() {
  const map = $('map');
  map.addEventListener('mousemove', onHover);
  map.addEventListener('click', (e) => {
    if (!state.map) return;
    const node = nodeAt(e);
    if (node >= 0) addKey(node);
  });
  // Ctrl (or ⌘) + wheel, and a touchpad pinch, zoom: into the region under the pointer,
  // or back out to the whole map. A plain wheel scrolls the page.
  map.addEventListener('wheel', (e) => {
    if (!state.map || !(e.ctrlKey || e.metaKey)) return;
    e.preventDefault();
    const node = nodeAt(e);
    if (e.deltaY < 0 && node >= 0 && !state.levels[state.level].nodes) {
      zoomInto(state.levels[state.level].labels[node]);
    } else if (e.deltaY > 0) {
      zoomOut();
    }
  }, { passive: false });
  map.addEventListener('mouseleave', () => {
    state.hover = -1;
    drawOverlay();
  });
  $('clear-keys').addEventListener('click', () => {
    state.keys = [];
    keysChanged();
  });
  $('widen').addEventListener('click', () => {
    if (!state.map) return;
    state.steps++;
    state.threshold = state.steps * state.map.t_step;
    renderThreshold();
    state.resultsOffset = 0;
    runSearch();
  });
  $('reset-t').addEventListener('click', () => {
    state.steps = 0;
    state.threshold = 0;
    renderThreshold();
    state.resultsOffset = 0;
    runSearch();
  });
  $('mirror').addEventListener('change', () => {
    state.resultsOffset = 0;
    runSearch();
  });
  $('search-files').addEventListener('input', debounce(() => {
    state.resultsOffset = 0;
    runSearch();
  }, 300));
  $('order').addEventListener('change', () => {
    state.resultsOffset = 0;
    runSearch();
  });
  $('max-frames').addEventListener('input', debounce(() => {
    state.resultsOffset = 0;
    runSearch();
  }, 300));
  $('results-prev').addEventListener('click', () => {
    state.resultsOffset = Math.max(0, state.resultsOffset - RESULTS_PAGE);
    runSearch();
  });
  $('results-next').addEventListener('click', () => {
    state.resultsOffset += RESULTS_PAGE;
    runSearch();
  });
  $('file-filter').addEventListener('input', debounce((e) => {
    state.files.filter = e.target.value.trim();
    state.files.offset = 0;
    loadFiles();
  }, 200));
  $('files-prev').addEventListener('click', () => {
    state.files.offset = Math.max(0, state.files.offset - FILES_PAGE);
    loadFiles();
  });
  $('files-next').addEventListener('click', () => {
    state.files.offset += FILES_PAGE;
    loadFiles();
  });
  $('banner-load').addEventListener('click', () => loadMap().catch((e) => showError(`map: ${e.message}`)));
}

wire();
pollStatus();
setInterval(pollStatus, STATUS_EVERY_MS);
// Until the first map exists, look more often.
const early = setInterval(() => {
  if (state.map) clearInterval(early);
  else pollStatus();
}, 1000);
