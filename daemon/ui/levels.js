// Cluster levels on the web page (issue 17): the levels of /api/map (level 0 the overview,
// the last the paper's clustering) plus a last "nodes" level where every node is its own
// region; per-region figures; the region to zoom into; a region's main postures.
// Pure functions of the map reply, no DOM.

/// The levels to show: the daemon's, then one region per node.
export function levelsOf(m) {
  const n = m.grid.nx * m.grid.ny;
  const levels = (m.levels && m.levels.length)
    ? m.levels.map((l) => ({ clusters: l.clusters, labels: l.labels, icons: l.icons, nodes: false }))
    : [{ clusters: m.clusters.length, labels: m.labels, icons: m.clusters.map((c) => c.icon_node), nodes: false }];
  const identity = Array.from({ length: n }, (_, i) => i);
  levels.push({ clusters: n, labels: identity, icons: identity, nodes: true });
  for (const l of levels) {
    l.stats = regionStats(m, l);
    l.room = l.nodes ? null : roomOf(m, l.labels);
  }
  return levels;
}

/// Room of every node (as engine::levels::room): the largest r such that the
/// (2r + 1)-node square centred on the node lies on the map and in the node's region; an
/// icon of half-size (r + 0.5) cells centred there stays inside its region.
export function roomOf(m, labels) {
  const { nx, ny } = m.grid;
  const n = nx * ny;
  const room = new Array(n).fill(-1);
  const same = (id, dx, dy) => {
    const x = (id % nx) + dx;
    const y = Math.floor(id / nx) + dy;
    if (x < 0 || y < 0 || x >= nx || y >= ny) return -1;
    const k = y * nx + x;
    return labels[k] === labels[id] ? k : -1;
  };
  const around = [[-1, -1], [0, -1], [1, -1], [-1, 0], [1, 0], [-1, 1], [0, 1], [1, 1]];
  let frontier = [];
  for (let id = 0; id < n; id++) {
    if (around.some(([dx, dy]) => same(id, dx, dy) < 0)) {
      room[id] = 0;
      frontier.push(id);
    }
  }
  for (let r = 1; frontier.length; r++) {
    const next = [];
    for (const id of frontier) {
      for (const [dx, dy] of around) {
        const k = same(id, dx, dy);
        if (k >= 0 && room[k] < 0) {
          room[k] = r;
          next.push(k);
        }
      }
    }
    frontier = next;
  }
  return room;
}

/// Whether node `node` lies in the zoomed region `zoom` ({level, label} of `levels`, or
/// null when not zoomed: every node does).
export function inZoom(levels, zoom, node) {
  return !zoom || levels[zoom.level].labels[node] === zoom.label;
}

/// Per region: node count, frames, grid bounding box.
function regionStats(m, level) {
  const { nx } = m.grid;
  const stats = Array.from({ length: level.clusters }, () => ({
    nodes: 0, frames: 0, x0: Infinity, y0: Infinity, x1: -1, y1: -1,
  }));
  level.labels.forEach((l, node) => {
    const s = stats[l];
    const x = node % nx;
    const y = Math.floor(node / nx);
    s.nodes++;
    s.frames += m.frame_counts[node] || 0;
    s.x0 = Math.min(s.x0, x);
    s.y0 = Math.min(s.y0, y);
    s.x1 = Math.max(s.x1, x);
    s.y1 = Math.max(s.y1, y);
  });
  return stats;
}

/// Display name of level `i` of `levels`.
export function levelName(levels, i) {
  const l = levels[i];
  if (l.nodes) return 'nodes';
  if (i === 0) return `overview · ${l.clusters}`;
  if (i === levels.length - 2) return `paper's · ${l.clusters}`;
  return `${l.clusters}`;
}

/// The view (in nodes) that shows region `label` of `level` with a margin of one node,
/// square-ish and inside the grid: {x0, y0, w, h}.
export function regionView(m, level, label) {
  const { nx, ny } = m.grid;
  const s = level.stats[label];
  let w = s.x1 - s.x0 + 3;
  let h = s.y1 - s.y0 + 3;
  const side = Math.min(Math.max(w, h, 4), Math.max(nx, ny));
  w = Math.min(nx, Math.max(w, Math.ceil(side * 0.75)));
  h = Math.min(ny, Math.max(h, Math.ceil(side * 0.75)));
  const cx = (s.x0 + s.x1 + 1) / 2;
  const cy = (s.y0 + s.y1 + 1) / 2;
  const x0 = Math.max(0, Math.min(nx - w, Math.round(cx - w / 2)));
  const y0 = Math.max(0, Math.min(ny - h, Math.round(cy - h / 2)));
  return { x0, y0, w, h };
}

/// Whether node `node` lies in `view`.
export function inView(m, view, node) {
  const x = node % m.grid.nx;
  const y = Math.floor(node / m.grid.nx);
  return x >= view.x0 && y >= view.y0 && x < view.x0 + view.w && y < view.y0 + view.h;
}

/// Up to `k` main postures of region `label` of level `li`: its own icon, then the icons
/// of the paper's clusters inside it, the most frames first; for a region of one paper cluster (or the
/// paper's level itself), its most visited nodes at least a few cells apart.
export function mainPostures(m, levels, li, label, k = 8) {
  const level = levels[li];
  if (level.nodes) return [label];
  const paper = levels[levels.length - 2];
  const members = [];
  level.labels.forEach((l, node) => { if (l === label) members.push(node); });
  const children = [...new Set(members.map((n) => paper.labels[n]))];
  if (children.length >= 2) {
    // The region's own icon (the one on the map) first, then its paper clusters' icons.
    const own = level.icons[label];
    const icons = children
      .sort((a, b) => paper.stats[b].frames - paper.stats[a].frames || a - b)
      .map((c) => paper.icons[c])
      .filter((n) => n !== own);
    return [own, ...icons].slice(0, k);
  }
  const { nx } = m.grid;
  const gap = Math.max(2, Math.round(Math.sqrt(members.length) / 3));
  const byFrames = members.sort((a, b) => (m.frame_counts[b] || 0) - (m.frame_counts[a] || 0) || a - b);
  const picked = [level.icons[label]];
  for (const n of byFrames) {
    if (picked.length >= k) break;
    const far = picked.every((p) => Math.max(Math.abs((p % nx) - (n % nx)),
      Math.abs(Math.floor(p / nx) - Math.floor(n / nx))) >= gap);
    if (far) picked.push(n);
  }
  return picked;
}

/// The level to show when zooming into region `label` of level `li`: the first finer level
/// that splits the region into two or more regions (a region can stay whole for a level or
/// two), else single nodes (the last level).
export function zoomLevel(levels, li, label) {
  const members = [];
  levels[li].labels.forEach((l, node) => { if (l === label) members.push(node); });
  for (let next = li + 1; next < levels.length - 1; next++) {
    const first = levels[next].labels[members[0]];
    if (members.some((n) => levels[next].labels[n] !== first)) return next;
  }
  return levels.length - 1;
}
