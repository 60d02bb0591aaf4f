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
  // (param.rs: v = (sin tv cos dphi, -sin tv sin dphi, cos tv) for the light at azimuth 0).
  function viewFromNative(x1, x2) {
    const tv = Math.hypot(x1, x2);
    if (tv === 0) return [0, 0, 1];
    const st = Math.sin(tv);
    return [st * (x1 / tv), -st * (x2 / tv), Math.cos(tv)];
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
  // Native (x1, x2) of map pixel (i, j); null outside the disk tv < 90 degrees.
  function mapCoords(i, j) {
    const x1 = ((i + 0.5) / MAP * 2 - 1) * (Math.PI / 2), x2 = (1 - (j + 0.5) / MAP * 2) * (Math.PI / 2);
    return Math.hypot(x1, x2) < Math.PI / 2 ? [x1, x2] : null;
  }
  const toMap = (x1, x2) => [((x1 / (Math.PI / 2) + 1) / 2) * MAP * MAP_SCALE, ((1 - x2 / (Math.PI / 2)) / 2) * MAP * MAP_SCALE];
  function drawMaps() {
    $("maps").textContent = "";
    const c = state.channel, l = lightAt(state.incidence);
    const grid = models.map((m, k) => {
      const vals = new Float64Array(MAP * MAP).fill(NaN);
      for (let j = 0; j < MAP; j++) for (let i = 0; i < MAP; i++) {
        const x = mapCoords(i, j);
        if (x) vals[j * MAP + i] = m.fitted(channelOf(k, c), l, viewFromNative(x[0], x[1]));
      }
      return vals;
    });
    let vmax = 0;
    grid[0].forEach((v) => { if (v > vmax) vmax = v; });
    if (!(vmax > 0)) vmax = 1;
    const scale = state.log ? (v) => (Math.log10(Math.max(v, vmax * 1e-4)) + 4 - Math.log10(vmax)) / 4 : (v) => v / vmax;
    const paint = (g, vals, color) => {
      const img = g.createImageData(MAP * MAP_SCALE, MAP * MAP_SCALE);
      for (let j = 0; j < MAP * MAP_SCALE; j++) for (let i = 0; i < MAP * MAP_SCALE; i++) {
        const v = vals[Math.floor(j / MAP_SCALE) * MAP + Math.floor(i / MAP_SCALE)], o = 4 * (j * MAP * MAP_SCALE + i);
        const rgb = Number.isFinite(v) ? color(v) : [255, 255, 255];
        img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
      }
      g.putImageData(img, 0, 0);
      const [cx, cy] = toMap(0, 0), [rx] = toMap(state.incidence, 0);
      g.strokeStyle = "#fff"; g.beginPath(); g.arc(rx, cy, 4, 0, 2 * Math.PI); g.stroke();
      g.strokeStyle = "#999"; g.beginPath(); g.arc(cx, cy, MAP * MAP_SCALE / 2 - 0.5, 0, 2 * Math.PI); g.stroke();
    };
    paint(panel(labels[0] + " (white circle: retro)"), grid[0], (v) => viridis(scale(v)));
    if (models.length > 1) {
      let dmax = 0;
      const diff = grid[1].map((v, i) => { const d = v - grid[0][i]; if (Math.abs(d) > dmax) dmax = Math.abs(d); return d; });
      paint(panel(labels[1] + " \u2212 " + labels[0] + " (\u00b1" + fmt(dmax || 1) + ")"), diff, (d) => diverging(d / (dmax || 1)));
    }
    let note = "colour: " + (state.log ? "log10 of the value, 4 decades" : "linear") + ", 0 to " + fmt(vmax) + " (the first model's maximum)";
    if (data) {
      const idx = samplesAt(state.incidence);
      const gd = panel("measured (" + idx.length + " samples)"), gm = panel("model \u2212 data");
      gd.fillStyle = "#f4f4f6"; gd.beginPath(); gd.arc(MAP, MAP, MAP - 0.5, 0, 2 * Math.PI); gd.fill();
      gm.fillStyle = "#f4f4f6"; gm.beginPath(); gm.arc(MAP, MAP, MAP - 0.5, 0, 2 * Math.PI); gm.fill();
      const dts = idx.map((i) => (data.segments ? (data.hi[c][i] - data.lo[c][i]) / 2 : 0));
      let dscale = Math.max(0, ...dts);
      const diffs = idx.map((i) => models[0].fitted(c, lightAt(data.tl[i]), viewFromNative(data.x1[i], data.x2[i])) - data.y[c][i]);
      if (!(dscale > 0)) dscale = Math.max(1e-12, ...diffs.map(Math.abs));
      idx.forEach((i, n) => {
        const [x, y] = toMap(data.x1[i], data.x2[i]);
        const a = viridis(scale(data.y[c][i])), b = diverging(diffs[n] / dscale);
        gd.fillStyle = "rgb(" + a + ")"; gd.fillRect(x - 2, y - 2, 4, 4);
        gm.fillStyle = "rgb(" + b + ")"; gm.fillRect(x - 2, y - 2, 4, 4);
      });
      note += "; model \u2212 data in red (model above) and blue (below), full colour at \u00b1" + fmt(dscale) + (data.segments ? " (the largest segment half width)" : " (the largest difference)");
    }
    $("map-note").textContent = note;
  }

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
