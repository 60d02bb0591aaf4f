// The page of `ratbrdf view`: plots drawn with canvas 2-D calls from the
// models' values computed by RatEval (evaluator.js, the Rust evaluator
// mirrored). No framework, no network. `window.ratbrdf` exposes what the
// page computes, for tests (tests/view_browser.rs).
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const showError = (msg) => { const e = $("error"); e.hidden = false; e.textContent = msg; };
  window.addEventListener("error", (ev) => showError("error: " + ev.message));

  const payload = JSON.parse($("ratbrdf-data").textContent);
  const models = payload.models.map((m) => new RatEval.Model(m.file));
  const labels = payload.models.map((m) => m.label);
  const data = payload.data;
  const DEG = Math.PI / 180;
  const COLORS = ["#0b5fa5", "#d9480f"];
  const state = {
    incidence: 30 * DEG, channel: payload.channel, log: false,
    lightTheta: 20 * DEG, lightPhi: 135 * DEG, retro: false, exposure: 0, sphereModel: 0, tint: true,
  };

  // The channel of model `m` shown for the picked channel: the same name,
  // else the same index, else its first.
  function channelOf(m, c) {
    const name = models[0].names[c];
    const byName = models[m].names.indexOf(name);
    if (byName >= 0) return byName;
    return c < models[m].names.length ? c : 0;
  }

  // Light and view in the plane of incidence: light at incidence `t`,
  // azimuth 0; view at signed angle `s` (positive on the light's side).
  const lightAt = (t) => [Math.sin(t), 0, Math.cos(t)];
  const viewAt = (s) => [Math.sin(s), 0, Math.cos(s)];
  // Native coordinates (x1, x2) = tv (cos dphi, sin dphi) to a view direction
  // (param.rs: v = (sin tv cos dphi, -sin tv sin dphi, cos tv) for the light at azimuth 0),
  // tv clamped to 90 degrees as `to_dirs` does (a sample written just past the horizon).
  function viewFromNative(x1, x2) {
    const r = Math.hypot(x1, x2);
    if (r === 0) return [0, 0, 1];
    const tv = Math.min(r, Math.PI / 2), st = Math.sin(tv);
    return [st * (x1 / r), -st * (x2 / r), Math.cos(tv)];
  }

  // ---- data at an incidence ----
  const incidences = [];
  if (data) {
    const seen = new Map();
    data.tl.forEach((t) => { const k = t.toFixed(5); seen.set(k, (seen.get(k) || 0) + 1); });
    for (const [k] of seen) incidences.push(Number(k));
    incidences.sort((a, b) => a - b);
  }
  const INC_MATCH = 1e-3; // rad: samples within this of the incidence are drawn
  function samplesAt(t) {
    if (!data) return [];
    const out = [];
    for (let i = 0; i < data.tl.length; i++) if (Math.abs(data.tl[i] - t) <= INC_MATCH) out.push(i);
    return out;
  }
  const outlierSet = data ? data.outliers.map((l) => new Set(l)) : [];

  // ---- the plane-of-incidence curve ----
  const CURVE_N = 361;
  function planeCurve() {
    const l = lightAt(state.incidence);
    const s = [], values = models.map(() => []);
    for (let i = 0; i < CURVE_N; i++) {
      const a = (-90 + (180 * i) / (CURVE_N - 1)) * DEG;
      s.push(a);
      models.forEach((m, k) => values[k].push(m.fitted(channelOf(k, state.channel), l, viewAt(a))));
    }
    return { incidence: state.incidence, channel: state.channel, s, values };
  }

  function niceTicks(lo, hi, n) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const step0 = span / n, mag = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 5, 10].map((f) => f * mag).find((st) => st >= step0);
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12 * span; v += step) out.push(Math.abs(v) < 1e-14 * span ? 0 : v);
    return out;
  }
  const fmt = (v) => (Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(1) : String(Number(v.toPrecision(4))));

  function drawPlane() {
    const cv = $("plane"), g = cv.getContext("2d");
    const W = cv.width, H = cv.height, L = 70, R = 16, T = 14, B = 40;
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    const curve = planeCurve();
    const c = state.channel;
    const idx = samplesAt(state.incidence).filter((i) => Math.abs(data.x2[i]) <= payload.inPlane);
    let ymax = 0;
    curve.values.forEach((vs) => vs.forEach((v) => { if (Number.isFinite(v)) ymax = Math.max(ymax, v); }));
    for (const i of idx) {
      ymax = Math.max(ymax, data.y[c][i]);
      if (data.segments) ymax = Math.max(ymax, data.hi[c][i]);
    }
    if (!(ymax > 0)) ymax = 1;
    const logMin = ymax * 1e-4;
    const ty = state.log
      ? (v) => { const w = Math.max(v, logMin); return T + (H - T - B) * (1 - (Math.log10(w) - Math.log10(logMin)) / (Math.log10(ymax * 1.1) - Math.log10(logMin))); }
      : (v) => T + (H - T - B) * (1 - v / (ymax * 1.05));
    const tx = (a) => L + ((W - L - R) * (a / DEG + 90)) / 180;
    // axes and grid
    g.strokeStyle = "#e3e3e8"; g.fillStyle = "#333"; g.font = "11px sans-serif"; g.lineWidth = 1;
    for (const d of [-90, -60, -30, 0, 30, 60, 90]) {
      const x = tx(d * DEG); g.beginPath(); g.moveTo(x, T); g.lineTo(x, H - B); g.stroke();
      g.textAlign = "center"; g.fillText(d + "\u00b0", x, H - B + 14);
    }
    const yt = state.log
      ? niceTicks(Math.ceil(Math.log10(logMin)), Math.floor(Math.log10(ymax * 1.1)), 5).map((e) => Math.pow(10, e))
      : niceTicks(0, ymax * 1.05, 6);
    g.textAlign = "right";
    for (const v of yt) { const y = ty(v); g.beginPath(); g.moveTo(L, y); g.lineTo(W - R, y); g.stroke(); g.fillText(fmt(v), L - 4, y + 4); }
    g.strokeStyle = "#888"; g.strokeRect(L, T, W - L - R, H - T - B);
    g.textAlign = "center";
    g.fillText("view angle in the plane of incidence (degrees); retro at +" + (state.incidence / DEG).toFixed(1) + "\u00b0", (L + W - R) / 2, H - 8);
    // retro and mirror markers
    g.setLineDash([4, 4]); g.strokeStyle = "#bbb";
    for (const a of [state.incidence, -state.incidence]) { const x = tx(a); g.beginPath(); g.moveTo(x, T); g.lineTo(x, H - B); g.stroke(); }
    g.setLineDash([]);
    // measured samples and segments
    if (data) {
      for (const i of idx) {
        const x = tx(data.x1[i]), out = outlierSet[c] && outlierSet[c].has(i);
        g.strokeStyle = out ? "#c92a2a" : "#555"; g.fillStyle = out ? "#c92a2a" : "#222";
        if (data.segments) { g.beginPath(); g.moveTo(x, ty(data.lo[c][i])); g.lineTo(x, ty(data.hi[c][i])); g.stroke(); }
        g.beginPath(); g.arc(x, ty(data.y[c][i]), 2.2, 0, 2 * Math.PI); g.fill();
      }
    }
    // model curves
    curve.values.forEach((vs, k) => {
      g.strokeStyle = COLORS[k]; g.lineWidth = 2; g.setLineDash(k === 0 ? [] : [7, 4]);
      g.beginPath();
      vs.forEach((v, i) => { const x = tx(curve.s[i]), y = ty(v); if (i === 0) g.moveTo(x, y); else g.lineTo(x, y); });
      g.stroke();
    });
    g.setLineDash([]); g.lineWidth = 1;
    // legend
    g.textAlign = "left"; g.font = "12px sans-serif";
    labels.forEach((lab, k) => {
      g.fillStyle = COLORS[k]; g.fillRect(L + 10, T + 10 + 16 * k, 22, 3);
      g.fillStyle = "#222"; g.fillText(lab + " (channel " + models[k].names[channelOf(k, c)] + ")", L + 38, T + 15 + 16 * k);
    });
    let note = "";
    if (data) {
      const outside = idx.filter((i) => {
        if (!data.segments) return false;
        const v = models[0].fitted(c, lightAt(data.tl[i]), viewFromNative(data.x1[i], data.x2[i]));
        return !(v >= data.lo[c][i] && v <= data.hi[c][i]) && !(outlierSet[c] && outlierSet[c].has(i));
      }).length;
      note = idx.length
        ? idx.length + " measured samples in this plane" + (data.segments ? " with their segments (" + data.tolerance + "); " + outside + " outside them for " + labels[0] : "; " + data.tolerance)
        : "no measured samples at this incidence: pick a measured one with the buttons";
      if (data.outliers.some((l) => l.length)) note += "; red: the model's listed outliers";
    } else {
      note = "no data file given (--data FILE draws the measured samples)";
    }
    $("plane-note").textContent = note;
  }

  // ---- the lobe maps ----
  const MAP = 120, MAP_SCALE = 2;
  function viridis(t) {
    t = Math.min(1, Math.max(0, t));
    const c = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
    const x = t * 4, i = Math.min(3, Math.floor(x)), f = x - i;
    return c[i].map((a, k) => Math.round(a + (c[i + 1][k] - a) * f));
  }
  function diverging(t) {
    t = Math.min(1, Math.max(-1, t));
    return t >= 0 ? [255, Math.round(255 * (1 - t)), Math.round(255 * (1 - t))] : [Math.round(255 * (1 + t)), Math.round(255 * (1 + t)), 255];
  }
  function panel(title) {
    const div = document.createElement("div"); div.className = "panel";
    const cv = document.createElement("canvas"); cv.width = MAP * MAP_SCALE; cv.height = MAP * MAP_SCALE;
    const cap = document.createElement("div"); cap.textContent = title;
    div.appendChild(cv); div.appendChild(cap); $("maps").appendChild(div);
    const g = cv.getContext("2d"); g.fillStyle = "#fff"; g.fillRect(0, 0, cv.width, cv.height);
    return g;
  }
  // The maps are drawn in the first model's own planar coordinates at the
  // incidence (param.rs module docs, light at azimuth 0): pixel (i, j) is a
  // point (x1, x2) of the square [-R, R]^2 (x1 to the right, x2 up), and its
  // direction pair is the inverse map at that point; pixels with no valid
  // pair (view below the surface, or outside the map's range) are blank.
  // `forward` is the same map from a pair (the evaluator's coordinates).
  const dot3 = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  // The mirror of l about the unit vector b: 2 (l.b) b - l.
  const mirrorAbout = (l, b) => { const d = 2 * dot3(l, b); return [d * b[0] - l[0], d * b[1] - l[1], d * b[2] - l[2]]; };
  const polarDir = (x1, x2) => {
    const t = Math.hypot(x1, x2), st = Math.sin(t);
    return t > 0 ? [st * (x1 / t), st * (x2 / t), Math.cos(t)] : [0, 0, 1];
  };
  const halfProj = (l, v) => {
    const h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]], s = Math.hypot(h[0], h[1]);
    if (!(s > 0)) return [0, 0];
    const t = RatEval.atan2(s, h[2]);
    return [t * (h[0] / s), t * (h[1] / s)];
  };
  // The mirror of l about the unit vector of polar coordinates (x1, x2)
  // (the back vector, the half vector), null out of range or where l is
  // more than 90 degrees from it (l + the mirror would point away from it).
  const mirrorAt = (l, x1, x2) => {
    if (!(Math.hypot(x1, x2) < Math.PI / 2)) return null;
    const b = polarDir(x1, x2);
    return dot3(l, b) > 0 ? mirrorAbout(l, b) : null;
  };
  // The second and third of the evaluator's coordinates (the projected maps).
  const planar12 = (m, l, v) => { const x = m.map(l, v).x; return [x[1], x[2]]; };
  const MAP_PARAMS = {
    native: {
      extent: Math.PI / 2, reach: () => Math.PI / 2, name: "native: the view direction", axes: ["\u03b8v cos \u0394\u03c6", "\u03b8v sin \u0394\u03c6"],
      inverse: (l, x1, x2) => (Math.hypot(x1, x2) < Math.PI / 2 ? viewFromNative(x1, x2) : null),
      forward: planar12,
    },
    back: {
      // b = (sin tb cos pb, sin tb sin pb, cos tb); v' = 2 (l.b) b - l, v = (-v'x, -v'y, v'z).
      extent: Math.PI / 2, reach: (t) => Math.PI / 4 + t / 2, name: "back: the back vector b = normalize(l + v'), v' = v mirrored about n", axes: ["\u03b8b cos \u03c6b", "\u03b8b sin \u03c6b"],
      inverse: (l, x1, x2) => { const vp = mirrorAt(l, x1, x2); return vp && vp[2] > 0 ? [-vp[0], -vp[1], vp[2]] : null; },
      forward: planar12,
    },
    "light-view": {
      // v = cos tvl l + sin tvl (cos a e1 + sin a e2), e1 = (-cos tl, 0, sin tl), e2 = (0, -1, 0).
      extent: Math.PI, reach: (t) => Math.PI / 2 + t, name: "light-view: the view direction seen from the light", axes: ["\u03b8vl cos a", "\u03b8vl sin a"],
      inverse: (l, x1, x2) => {
        const t = Math.hypot(x1, x2);
        if (!(t < Math.PI)) return null;
        const c = Math.cos(t), s = t > 0 ? Math.sin(t) / t : 1;
        const e1 = [-l[2], 0, l[0]];
        const v = [c * l[0] + s * x1 * e1[0], c * l[1] - s * x2, c * l[2] + s * x1 * e1[2]];
        return v[2] > 0 ? v : null;
      },
      forward: planar12,
    },
    rusinkiewicz: {
      // h = (sin th cos ph, sin th sin ph, cos th); v = 2 (h.l) h - l.
      extent: Math.PI / 2, reach: (t) => Math.PI / 4 + t / 2, name: "Rusinkiewicz: the half vector h = normalize(l + v)", axes: ["\u03b8h cos \u03c6h", "\u03b8h sin \u03c6h"],
      inverse: (l, x1, x2) => { const v = mirrorAt(l, x1, x2); return v && v[2] > 0 ? v : null; },
      forward: (m, l, v) => halfProj(l, v),
    },
    cartesian: {
      extent: 1, reach: () => 1, name: "Cartesian: the view direction's x and y", axes: ["vx", "vy"],
      inverse: (l, x1, x2) => { const r2 = x1 * x1 + x2 * x2; return r2 < 1 ? [x1, x2, Math.sqrt(1 - r2)] : null; },
      forward: (m, l, v) => { const x = m.map(l, v).x; return [x[3], x[4]]; },
    },
  };
  // A parametrization without a planar map (the page refuses raw models, but
  // a future one lands here): native coordinates, and the caption says so.
  const mapParam = MAP_PARAMS[models[0].param] ||
    Object.assign({}, MAP_PARAMS.native, { name: "native coordinates (the model's " + models[0].param + " coordinates have no planar map)" });
  // The map's half width at incidence t: the farthest point with a view
  // above the surface (back and half vector: pi/4 + t/2, light-view: pi/2 + t),
  // rounded up to a multiple of 15 degrees, at most the map's own range.
  const ANGLES = mapParam.extent !== 1, STEP = Math.PI / 12;
  const mapRange = (t) => (ANGLES ? Math.min(mapParam.extent, Math.ceil(mapParam.reach(t) / STEP - 1e-9) * STEP) : 1);
  let MAP_R = mapRange(state.incidence);
  // (x1, x2) of the centre of map pixel (i, j).
  const mapCoords = (i, j) => [((i + 0.5) / MAP * 2 - 1) * MAP_R, (1 - (j + 0.5) / MAP * 2) * MAP_R];
  // The direction pair of map pixel (i, j) at incidence t, or null.
  function mapPair(i, j, t) {
    const l = lightAt(t), [x1, x2] = mapCoords(i, j), v = mapParam.inverse(l, x1, x2);
    return v ? { x: [x1, x2], l, v } : null;
  }
  // Whether the first model extrapolates at a map pixel: its coordinates
  // other than the incidence outside the domain box (as the sphere's tint,
  // with the same slack), or the incidence outside the box's range by more
  // than 1e-6 rad (the file's domain is written to 8 digits, the slider's
  // 15.0 degrees may fall a few 1e-9 below a range that starts there).
  const TL_FIRST = ["native", "back", "light-view"].includes(models[0].param);
  function planarOutside(m, l, v) {
    const r = m.map(l, v), f = m.file;
    if (!r.above) return false;
    for (let j = TL_FIRST ? 1 : 0; j < m.dim; j++) {
      const lo = f.domain_min[j], hi = f.domain_max[j], slack = 1e-9 * (hi - lo);
      if (!(r.x[j] >= lo - slack && r.x[j] <= hi + slack)) return true;
    }
    return false;
  }
  const incidenceOutside = (t) => TL_FIRST && !(t >= models[0].file.domain_min[0] - 1e-6 && t <= models[0].file.domain_max[0] + 1e-6);
  const toMap = (x1, x2) => [((x1 / MAP_R + 1) / 2) * MAP * MAP_SCALE, ((1 - x2 / MAP_R) / 2) * MAP * MAP_SCALE];
  const mapGrid = { incidence: NaN, channel: -1, pairs: [], values: [] };
  function drawMaps() {
    $("maps").textContent = "";
    const c = state.channel, l = lightAt(state.incidence);
    MAP_R = mapRange(state.incidence);
    const pairs = [];
    for (let j = 0; j < MAP; j++) for (let i = 0; i < MAP; i++) pairs.push(mapPair(i, j, state.incidence));
    const grid = models.map((m, k) => {
      const vals = new Float64Array(MAP * MAP).fill(NaN);
      pairs.forEach((p, n) => { if (p) vals[n] = m.fitted(channelOf(k, c), p.l, p.v); });
      return vals;
    });
    const tlOut = incidenceOutside(state.incidence);
    const outside = pairs.map((p) => !!p && (tlOut || planarOutside(models[0], p.l, p.v)));
    Object.assign(mapGrid, { incidence: state.incidence, channel: c, pairs, values: grid, outside });
    let vmax = 0;
    grid[0].forEach((v) => { if (v > vmax) vmax = v; });
    if (!(vmax > 0)) vmax = 1;
    const scale = state.log ? (v) => (Math.log10(Math.max(v, vmax * 1e-4)) + 4 - Math.log10(vmax)) / 4 : (v) => v / vmax;
    const retro = mapParam.forward(models[0], l, l), mirror = mapParam.forward(models[0], l, [-l[0], -l[1], l[2]]);
    const marks = (g) => {
      const [cx, cy] = toMap(0, 0), [rx, ry] = toMap(retro[0], retro[1]), [mx, my] = toMap(mirror[0], mirror[1]);
      // axes, and rings every 15 degrees (30 beyond 90; 0.25 for Cartesian)
      g.strokeStyle = "rgba(0,0,0,0.18)"; g.beginPath(); g.moveTo(0, cy); g.lineTo(MAP * MAP_SCALE, cy); g.moveTo(cx, 0); g.lineTo(cx, MAP * MAP_SCALE); g.stroke();
      const ring = ANGLES ? (MAP_R > Math.PI / 2 + 1e-9 ? 2 : 1) * STEP : 0.25;
      for (let r = ring; r < MAP_R - 1e-9; r += ring) { g.beginPath(); g.arc(cx, cy, (r / MAP_R) * (MAP * MAP_SCALE / 2), 0, 2 * Math.PI); g.stroke(); }
      g.strokeStyle = "#999"; g.beginPath(); g.arc(cx, cy, MAP * MAP_SCALE / 2 - 0.5, 0, 2 * Math.PI); g.stroke();
      g.lineWidth = 1.5;
      g.strokeStyle = "#fff"; g.beginPath(); g.arc(rx, ry, 4, 0, 2 * Math.PI); g.stroke();
      g.strokeStyle = "#000"; g.beginPath(); g.arc(rx, ry, 5.5, 0, 2 * Math.PI); g.stroke();
      g.strokeStyle = "#fff"; g.beginPath(); g.moveTo(mx - 4, my - 4); g.lineTo(mx + 4, my + 4); g.moveTo(mx - 4, my + 4); g.lineTo(mx + 4, my - 4); g.stroke();
      g.lineWidth = 1;
    };
    const paint = (g, vals, color, pale) => {
      const img = g.createImageData(MAP * MAP_SCALE, MAP * MAP_SCALE);
      for (let j = 0; j < MAP * MAP_SCALE; j++) for (let i = 0; i < MAP * MAP_SCALE; i++) {
        const n = Math.floor(j / MAP_SCALE) * MAP + Math.floor(i / MAP_SCALE), v = vals[n], o = 4 * (j * MAP * MAP_SCALE + i);
        let rgb = Number.isFinite(v) ? color(v) : pairs[n] ? [244, 244, 246] : [255, 255, 255];
        // paled where the first model extrapolates (outside its domain box)
        if (pale && outside[n] && Number.isFinite(v)) rgb = rgb.map((x) => Math.round(0.55 * x + 0.45 * 255));
        img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
      }
      g.putImageData(img, 0, 0);
      marks(g);
    };
    const [ax, ay] = mapParam.axes;
    $("map-caption").textContent = "The lobe at this incidence in the coordinates of " + labels[0] + ", " + mapParam.name +
      ": " + ax + " to the right, " + ay + " up, \u00b1" + (ANGLES ? Math.round(MAP_R / DEG) + "\u00b0 (rings every " + (MAP_R > Math.PI / 2 + 1e-9 ? 30 : 15) + "\u00b0)" : "1 (rings every 0.25)");
    paint(panel(labels[0] + " (" + ax + ", " + ay + ")"), grid[0], (v) => viridis(scale(v)), true);
    if (models.length > 1) {
      let dmax = 0;
      const diff = grid[1].map((v, i) => { const d = v - grid[0][i]; if (Math.abs(d) > dmax) dmax = Math.abs(d); return d; });
      paint(panel(labels[1] + " \u2212 " + labels[0] + " (\u00b1" + fmt(dmax || 1) + ")"), diff, (d) => diverging(d / (dmax || 1)), true);
    }
    let note = "azimuths from the light's; circle: retro, cross: mirror; blank: no view above the surface; paled: outside the domain box (extrapolated); colour " +
      (state.log ? "log10, 4 decades" : "linear") + ", 0 to " + fmt(vmax) + " (the first model's maximum)" +
      (tlOut ? "; this incidence is outside " + labels[0] + "'s fitted range (" + (models[0].file.domain_min[0] / DEG).toFixed(1) + "\u00b0 to " +
        (models[0].file.domain_max[0] / DEG).toFixed(1) + "\u00b0): all of the map is extrapolated" : "");
    if (data) {
      const idx = samplesAt(state.incidence);
      const nanGrid = new Float64Array(MAP * MAP).fill(NaN);
      const gd = panel("measured (" + idx.length + " samples)"), gm = panel("model \u2212 data");
      paint(gd, nanGrid, null, false); paint(gm, nanGrid, null, false);
      const dts = idx.map((i) => (data.segments ? (data.hi[c][i] - data.lo[c][i]) / 2 : 0));
      let dscale = Math.max(0, ...dts);
      const diffs = idx.map((i) => models[0].fitted(c, lightAt(data.tl[i]), viewFromNative(data.x1[i], data.x2[i])) - data.y[c][i]);
      if (!(dscale > 0)) dscale = Math.max(1e-12, ...diffs.map(Math.abs));
      idx.forEach((i, n) => {
        const [x, y] = toMap(...samplePlanar(i));
        const a = viridis(scale(data.y[c][i])), b = diverging(diffs[n] / dscale);
        gd.fillStyle = "rgb(" + a + ")"; gd.fillRect(x - 2, y - 2, 4, 4);
        gm.fillStyle = "rgb(" + b + ")"; gm.fillRect(x - 2, y - 2, 4, 4);
      });
      note += "; model \u2212 data: red above, blue below, full at \u00b1" + fmt(dscale) + (data.segments ? " (the largest segment half width)" : " (the largest difference)");
    }
    $("map-note").textContent = note;
  }
  // Sample i of the data (native coordinates) at its place on the map.
  const samplePlanar = (i) => mapParam.forward(models[0], lightAt(data.tl[i]), viewFromNative(data.x1[i], data.x2[i]));

  // ---- the sphere ----
  const sphere = $("sphere");
  // Shading frame at pixel (px, py) of the sphere canvas (orthographic camera
  // along +z): {l, v} in the local frame (normal +z), or null off the sphere.
  function sphereDirs(px, py) {
    const W = sphere.width, H = sphere.height;
    const x = ((px + 0.5) / W) * 2 - 1, y = 1 - ((py + 0.5) / H) * 2;
    const r2 = x * x + y * y;
    if (r2 >= 1) return null;
    const n = [x, y, Math.sqrt(1 - r2)];
    // tangent t = normalize(y-axis x n), bitangent b = n x t
    let t = [n[2], 0, -n[0]];
    const tl = Math.hypot(t[0], t[2]);
    t = tl > 0 ? [t[0] / tl, 0, t[2] / tl] : [1, 0, 0];
    const b = [n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]];
    const light = lightWorld(), cam = [0, 0, 1];
    const local = (w) => [w[0] * t[0] + w[1] * t[1] + w[2] * t[2], w[0] * b[0] + w[1] * b[1] + w[2] * b[2], w[0] * n[0] + w[1] * n[1] + w[2] * n[2]];
    return { l: local(light), v: local(cam) };
  }
  function lightWorld() {
    if (state.retro) return [0, 0, 1];
    const st = Math.sin(state.lightTheta);
    return [st * Math.cos(state.lightPhi), st * Math.sin(state.lightPhi), Math.cos(state.lightTheta)];
  }
  // Radiance per channel at a pixel: f_r(l, v) cos(theta_l), 0 off the sphere or below the surface.
  function sphereRadiance(px, py) {
    const m = models[state.sphereModel], d = sphereDirs(px, py);
    const out = new Array(m.names.length).fill(0);
    if (!d) return out;
    m.channelsAt(d.l, d.v, false, out);
    const cl = Math.max(d.l[2], 0);
    return out.map((f) => f * cl);
  }
  function drawSphere() {
    const g = sphere.getContext("2d"), W = sphere.width, H = sphere.height;
    const m = models[state.sphereModel], nch = m.names.length;
    const rgb = nch === 3;
    const chans = rgb ? [0, 1, 2] : [channelOf(state.sphereModel, state.channel)];
    const rad = new Float64Array(W * H * 3);
    let peak = 0;
    for (let py = 0; py < H; py++) for (let px = 0; px < W; px++) {
      const r = sphereRadiance(px, py);
      for (let k = 0; k < 3; k++) {
        const v = r[chans[rgb ? k : 0]];
        const w = Number.isFinite(v) && v > 0 ? v : 0;
        rad[3 * (py * W + px) + k] = w;
        if (w > peak) peak = w;
      }
    }
    state.peak = peak;
    const gain = Math.pow(2, state.exposure) / (peak > 0 ? peak : 1);
    const img = g.createImageData(W, H);
    let outside = 0;
    for (let i = 0; i < W * H; i++) {
      for (let k = 0; k < 3; k++) img.data[4 * i + k] = Math.round(255 * Math.pow(Math.min(1, rad[3 * i + k] * gain), 1 / 2.2));
      img.data[4 * i + 3] = 255;
      const d = state.tint ? sphereDirs(i % W, Math.floor(i / W)) : null;
      if (d && d.l[2] > 0 && !m.inDomain(d.l, d.v)) {
        // extrapolated: towards magenta, the value still readable in the other channels
        img.data[4 * i] = Math.round(0.6 * img.data[4 * i] + 0.4 * 200);
        img.data[4 * i + 1] = Math.round(0.6 * img.data[4 * i + 1]);
        img.data[4 * i + 2] = Math.round(0.6 * img.data[4 * i + 2] + 0.4 * 200);
        outside++;
      }
    }
    g.putImageData(img, 0, 0);
    $("sphere-note").textContent = labels[state.sphereModel] + (rgb ? ", channels as RGB" : ", channel " + m.names[chans[0]]) +
      "; white = " + fmt(peak / Math.pow(2, state.exposure)) + " (peak radiance for unit irradiance), display gamma 2.2" +
      (state.tint ? "; magenta tint: directions outside the model's domain box (" + outside + " pixels), where it extrapolates" : "");
  }

  // ---- facts ----
  function drawFacts() {
    const box = $("facts");
    payload.models.forEach((m, k) => {
      const h = document.createElement("h3");
      const sw = document.createElement("span"); sw.className = "swatch"; sw.style.background = COLORS[k];
      h.appendChild(sw); h.appendChild(document.createTextNode((k === 0 ? "Model" : "Second model") + ": " + m.label));
      box.appendChild(h);
      const tb = document.createElement("table");
      for (const [a, b] of m.facts) {
        const tr = tb.insertRow(); const th = document.createElement("th"); th.textContent = a; tr.appendChild(th);
        tr.insertCell().textContent = b;
      }
      box.appendChild(tb);
    });
    if (data) {
      const d = $("data-facts");
      const h = document.createElement("h2"); h.textContent = "Data"; d.appendChild(h);
      const tb = document.createElement("table");
      const rows = [["file", data.source], ["samples", data.total + " in the file, " + data.selected + " selected, " + data.shown + " on this page"],
        ["thinned", data.thinned || "no: every selected sample is on the page"], ["segments", data.tolerance],
        ["measured incidences", incidences.map((t) => (t / DEG).toFixed(1) + "\u00b0").join(", ")], ["channels", data.channels.join(", ")]];
      for (const [a, b] of rows) { const tr = tb.insertRow(); const th = document.createElement("th"); th.textContent = a; tr.appendChild(th); tr.insertCell().textContent = b; }
      d.appendChild(tb);
    }
    $("footer").textContent = "Made by " + payload.generator + " (ratbrdf view). Values computed in this page by the evaluator's JavaScript mirror, in binary64.";
  }

  // ---- controls ----
  function setIncidence(deg) {
    const s = $("incidence");
    s.value = String(deg);
    state.incidence = Number(s.value) * DEG;
    redraw();
  }
  function redraw() {
    $("incidence-out").textContent = (state.incidence / DEG).toFixed(1) + "\u00b0";
    const near = incidences.find((t) => Math.abs(t - state.incidence) <= INC_MATCH);
    $("inc-note").textContent = data ? (near !== undefined ? "a measured incidence" : "between measured incidences (no samples drawn)") : "";
    drawPlane();
    drawMaps();
  }
  function init() {
    $("subtitle").textContent = labels.join(" vs ") + (data ? " \u2014 data " + data.source : "");
    const sel = $("channel");
    models[0].names.forEach((n, i) => { const o = document.createElement("option"); o.value = String(i); o.textContent = n; sel.appendChild(o); });
    sel.value = String(state.channel);
    sel.addEventListener("change", () => { state.channel = Number(sel.value); redraw(); drawSphere(); });
    const sm = $("sphere-model");
    labels.forEach((n, i) => { const o = document.createElement("option"); o.value = String(i); o.textContent = n; sm.appendChild(o); });
    sm.addEventListener("change", () => { state.sphereModel = Number(sm.value); drawSphere(); });
    const dl = $("incidences");
    incidences.forEach((t) => { const o = document.createElement("option"); o.value = (t / DEG).toFixed(1); dl.appendChild(o); });
    const inc = $("incidence");
    inc.addEventListener("input", () => { state.incidence = Number(inc.value) * DEG; redraw(); });
    const step = (dir) => {
      const cur = state.incidence, list = dir > 0 ? incidences.filter((t) => t > cur + 1e-9) : incidences.filter((t) => t < cur - 1e-9).reverse();
      if (list.length) { inc.value = String((list[0] / DEG).toFixed(1)); state.incidence = Number(inc.value) * DEG; redraw(); }
    };
    $("prev-inc").addEventListener("click", () => step(-1));
    $("next-inc").addEventListener("click", () => step(1));
    $("log").addEventListener("change", (e) => { state.log = e.target.checked; redraw(); });
    const bind = (id, key, conv, label) => {
      const el = $(id);
      const set = () => { state[key] = conv(Number(el.value)); $(id + "-out").textContent = label(Number(el.value)); };
      set();
      el.addEventListener("input", () => { set(); drawSphere(); });
    };
    bind("light-theta", "lightTheta", (v) => v * DEG, (v) => v + "\u00b0");
    bind("light-phi", "lightPhi", (v) => v * DEG, (v) => v + "\u00b0");
    bind("exposure", "exposure", (v) => v, (v) => (v > 0 ? "+" : "") + v);
    $("retro").addEventListener("change", (e) => { state.retro = e.target.checked; drawSphere(); });
    $("extrapolated").addEventListener("change", (e) => { state.tint = e.target.checked; drawSphere(); });
    let dragging = false;
    const drag = (ev) => {
      const r = sphere.getBoundingClientRect();
      const x = ((ev.clientX - r.left) / r.width) * 2 - 1, y = 1 - ((ev.clientY - r.top) / r.height) * 2;
      const rr = Math.min(0.999, Math.hypot(x, y));
      const theta = Math.asin(rr), phi = Math.atan2(y, x);
      $("light-theta").value = String(Math.round(theta / DEG)); $("light-phi").value = String(Math.round(phi / DEG));
      $("light-theta").dispatchEvent(new Event("input")); $("light-phi").dispatchEvent(new Event("input"));
      $("retro").checked = false; state.retro = false;
    };
    sphere.addEventListener("pointerdown", (ev) => { dragging = true; drag(ev); });
    sphere.addEventListener("pointermove", (ev) => { if (dragging) drag(ev); });
    window.addEventListener("pointerup", () => { dragging = false; });
    // Open at the first measured incidence, else the middle of the first model's incidence range.
    const t0 = incidences.length ? incidences[0]
      : ["native", "back", "light-view"].includes(models[0].param) ? (models[0].file.domain_min[0] + models[0].file.domain_max[0]) / 2 : 30 * DEG;
    inc.value = String((t0 / DEG).toFixed(1));
    state.incidence = Number(inc.value) * DEG;
    drawFacts();
    redraw();
    drawSphere();
  }

  window.ratbrdf = {
    models, labels,
    eval: (m, ch, l, v) => models[m].eval(ch, l, v),
    evalCos: (m, ch, l, v) => models[m].evalCos(ch, l, v),
    fitted: (m, ch, l, v) => models[m].fitted(ch, l, v),
    incidence: () => state.incidence,
    // The lobe maps: their coordinates, and per pixel (i right, j down) the
    // point, its direction pair, the models' values drawn there (strings),
    // and whether it is paled (the first model extrapolates there).
    mapInfo: () => ({ param: models[0].param, size: MAP, range: MAP_R, incidence: mapGrid.incidence, name: mapParam.name, axes: mapParam.axes, caption: $("map-caption").textContent }),
    mapPoint: (i, j) => {
      const p = mapGrid.pairs[j * MAP + i];
      return { x: mapCoords(i, j), l: p ? p.l : null, v: p ? p.v : null, values: mapGrid.values.map((g) => String(g[j * MAP + i])), paled: mapGrid.outside[j * MAP + i] };
    },
    // The measured samples drawn on the maps: [native tl, x1, x2 as on the page, map x1, x2].
    mapSamples: () => samplesAt(state.incidence).map((i) => [data.tl[i], data.x1[i], data.x2[i], ...samplePlanar(i)]),
    setIncidence, planeCurve, sphereDirs, sphereRadiance,
    spherePeak: () => state.peak,
    setTint: (on) => { state.tint = !!on; $("extrapolated").checked = !!on; drawSphere(); },
    setLight: (thetaDeg, phiDeg, retro) => {
      $("light-theta").value = String(thetaDeg); $("light-phi").value = String(phiDeg);
      state.lightTheta = thetaDeg * DEG; state.lightPhi = phiDeg * DEG; state.retro = !!retro; $("retro").checked = !!retro;
      drawSphere();
    },
    ready: false,
  };
  init();
  window.ratbrdf.ready = true;
})();
