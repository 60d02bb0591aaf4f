// ratbrdf's evaluator in JavaScript: a mirror of crates/ratbrdf-eval
// (param.rs `coords_lanes` / `coords_careful`, math.rs `atan2`, model.rs
// `Evaluator`), operation for operation in the same order, in binary64 as
// the Rust code. Every step is a plain IEEE operation (no fused multiply-add
// in JavaScript either), so a value here is the Rust evaluator's value; the
// browser test (tests/view_browser.rs) compares them. Reads a model in the
// JSON model format of docs/format.md.
"use strict";
const RatEval = (() => {
  const PI = Math.PI, FRAC_PI_2 = Math.PI / 2, FRAC_PI_4 = Math.PI / 4;
  const TAN_PI_8 = 0.41421356237309503;
  const ATAN_R = [
    -0.3333333333333333, 0.1999999999999552, -0.14285714284666542, 0.11111111015256361,
    -0.09090904578123903, 0.07692183190826087, -0.06664511447381948, 0.0585814891280221,
    -0.0508544973794026, 0.03923165829558719, -0.01917688711906226,
  ];
  const UNIT_SLACK = 8 * 2.220446049250313e-16;
  const SAFE_LO = 1e-300, SAFE_HI = 1e300, TINY = 1e-300;
  const MAX_DEGREE = 31;

  // math.rs atan_q1_lanes: atan(|y| / |x|) in [0, pi/2].
  function atanQ1(y, x) {
    const ax = Math.abs(x), ay = Math.abs(y);
    const steep = ay > ax;
    const mn = ax < ay ? ax : ay;
    const mx = ay > ax ? ay : ax;
    const big = mn > mx * TAN_PI_8;
    const num = mn - (big ? mx : 0);
    const den = mx + (big ? mn : 0);
    const z = den > 0 ? num / den : 0;
    const w = z * z;
    const c = ATAN_R;
    const w2 = w * w, zw = z * w;
    const w4 = w2 * w2;
    const w8 = w4 * w4;
    const q0 = w * c[1] + c[0], q1 = w * c[3] + c[2], q2 = w * c[5] + c[4];
    const q3 = w * c[7] + c[6], q4 = w * c[9] + c[8];
    const r0 = q1 * w2 + q0;
    const r1 = q3 * w2 + q2;
    const r2 = w2 * c[10] + q4;
    const poly = (r1 * w4 + r0) + r2 * w8;
    let r = z + zw * poly;
    r = r + (big ? FRAC_PI_4 : 0);
    return steep ? FRAC_PI_2 - r : r;
  }

  function negative(y) { return y < 0 || Object.is(y, -0); }

  // math.rs atan2.
  function atan2(y, x) {
    let r = atanQ1(y, x);
    r = x < 0 ? PI - r : r;
    return negative(y) ? -Math.abs(r) : Math.abs(r);
  }

  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

  // math.rs unit_lanes (one lane): [vector, ordinary].
  function unitLane(a) {
    const n2 = dot(a, a);
    const near = Math.abs(n2 - 1) <= UNIT_SLACK;
    if (near) return [a, true];
    const safe = n2 > SAFE_LO && n2 < SAFE_HI;
    const inv = 1 / Math.sqrt(n2);
    return [[a[0] * inv, a[1] * inv, a[2] * inv], safe];
  }

  // math.rs normalize; null for a zero or non-finite vector.
  function normalize(a) {
    const n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    if (Math.abs(n2 - 1) <= UNIT_SLACK) return a;
    if (n2 > SAFE_LO && n2 < SAFE_HI) {
      const inv = 1 / Math.sqrt(n2);
      return [a[0] * inv, a[1] * inv, a[2] * inv];
    }
    const m = Math.max(Math.abs(a[0]), Math.abs(a[1]), Math.abs(a[2]));
    if (!(m > 0 && Number.isFinite(m))) return null;
    const w = [a[0] / m, a[1] / m, a[2] / m];
    const len = Math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    const u = [w[0] / len, w[1] / len, w[2] / len];
    return u.every(Number.isFinite) ? u : null;
  }

  const N = [0, 0, 1];
  function hyp(x, y) {
    const s2 = x * x + y * y;
    return s2 > TINY && s2 < 1e300 ? Math.sqrt(s2) : Math.hypot(x, y);
  }
  function unit(a) { return normalize(a) || N; }
  function hemi(a) {
    let u = unit(a);
    if (u[2] < 0) u = unit([u[0], u[1], 0]);
    return u;
  }
  function canon(l, v) {
    const s = hyp(l[0], l[1]);
    if (s === 0) return [l, v];
    const c = l[0] / s, sn = l[1] / s;
    return [[s, 0, l[2]], [c * v[0] + sn * v[1], -sn * v[0] + c * v[1], v[2]]];
  }
  function proj(a) {
    const s = hyp(a[0], a[1]);
    if (s > 0) {
      const t = atan2(s, a[2]);
      return [t * (a[0] / s), t * (a[1] / s)];
    }
    return [0, 0];
  }
  function bothZero(a, b) { return a === 0 && b === 0; }

  // param.rs coords_lanes with one lane: [coords, l, v, ok].
  function coordsFast(param, l0, v0) {
    const [l, okl] = unitLane(l0);
    const [v, okv] = unitLane(v0);
    let ok = okl && okv && l[2] > 0 && v[2] > 0;
    const s2 = l[0] * l[0] + l[1] * l[1];
    const s = Math.sqrt(s2);
    const rot = s2 > TINY;
    ok = ok && (rot || bothZero(l[0], l[1]));
    const tl = atanQ1(s, l[2]);
    const norot = !rot;
    const scale = s + (norot ? 1 : 0);
    const rotated = (a) => [
      l[0] * a[0] + l[1] * a[1] + (norot ? a[0] : 0),
      l[0] * a[1] - l[1] * a[0] + (norot ? a[1] : 0),
    ];
    const polar = (x, y, raw, r2, theta) => {
      ok = ok && (r2 > TINY || bothZero(raw[0], raw[1]));
      const k = r2 > TINY ? theta / (Math.sqrt(r2) * scale) : 0;
      return [k * x, k * y];
    };
    let c;
    switch (param) {
      case "native": {
        const sv2 = v[0] * v[0] + v[1] * v[1];
        const tv = atanQ1(Math.sqrt(sv2), v[2]);
        const [x0, y0] = rotated(v);
        const [x, y] = polar(x0, y0, v, sv2, tv);
        c = [tl, x, -y];
        break;
      }
      case "back": {
        const b = [l[0] - v[0], l[1] - v[1], l[2] + v[2]];
        const sb2 = b[0] * b[0] + b[1] * b[1];
        const tb = atanQ1(Math.sqrt(sb2), b[2]);
        const [x0, y0] = rotated(b);
        const [x, y] = polar(x0, y0, b, sb2, tb);
        c = [tl, x, y];
        break;
      }
      case "light-view": {
        let [vx, vy] = rotated(v);
        vx = vx / scale;
        vy = vy / scale;
        const p1 = -l[2] * vx + s * v[2];
        const p2 = -vy;
        const sp2 = p1 * p1 + p2 * p2;
        const cosv = dot(l, v);
        const t = atan2(Math.sqrt(sp2), cosv);
        const away = sp2 > TINY;
        ok = ok && (away || bothZero(p1, p2));
        const k = away ? t / Math.sqrt(sp2) : 0;
        const x = away ? k * p1 : (cosv >= 0 ? 0 : PI);
        c = [tl, x, k * p2];
        break;
      }
      case "rusinkiewicz": {
        let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        const n2 = dot(h, h);
        ok = ok && n2 > TINY;
        const inv = 1 / Math.sqrt(n2);
        h = [h[0] * inv, h[1] * inv, h[2] * inv];
        const sh2 = h[0] * h[0] + h[1] * h[1];
        const sh = Math.sqrt(sh2);
        const th = atanQ1(sh, h[2]);
        const az = sh2 > TINY;
        ok = ok && (az || bothZero(h[0], h[1]));
        const cp = az ? h[0] / sh : 1;
        const sp = az ? h[1] / sh : 0;
        const t = [h[2] * cp, h[2] * sp, -sh];
        const bi = [-sp, cp, 0];
        const dd = [dot(l, t), dot(l, bi), dot(l, h)];
        const sd2 = dd[0] * dd[0] + dd[1] * dd[1];
        ok = ok && (sd2 > TINY || bothZero(dd[0], dd[1]));
        const pd = sd2 > TINY ? atan2(dd[1], dd[0]) : 0;
        c = [th, atanQ1(Math.sqrt(sd2), dd[2]), pd];
        break;
      }
      case "cartesian":
        c = [l[0], l[1], l[2], v[0], v[1], v[2]];
        break;
      default:
        throw new Error("unknown parametrization " + param);
    }
    return [c, l, v, ok];
  }

  // param.rs coords_careful: [coords, l, v] (l, v normalised, on the hemisphere).
  function coordsCareful(param, dl, dv) {
    const l0 = hemi(dl), v0 = hemi(dv);
    const [l, v] = canon(l0, v0);
    const tl = atan2(l[0], l[2]);
    let c;
    switch (param) {
      case "native": {
        const [x, y] = proj(v);
        c = [tl, x, -y];
        break;
      }
      case "back": {
        const [x, y] = proj([l[0] - v[0], l[1] - v[1], l[2] + v[2]]);
        c = [tl, x, y];
        break;
      }
      case "light-view": {
        const cl = l[2], sl = l[0];
        const p1 = -cl * v[0] + sl * v[2];
        const p2 = -v[1];
        const s = hyp(p1, p2);
        const cosv = dot(l, v);
        let x, y;
        if (s > 0) {
          const t = atan2(s, cosv);
          x = t * (p1 / s);
          y = t * (p2 / s);
        } else if (cosv >= 0) {
          x = 0; y = 0;
        } else {
          x = PI; y = 0;
        }
        c = [tl, x, y];
        break;
      }
      case "rusinkiewicz": {
        const h = normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]]) || N;
        const sh = hyp(h[0], h[1]);
        const th = atan2(sh, h[2]);
        const cp = sh > 0 ? h[0] / sh : 1, sp = sh > 0 ? h[1] / sh : 0;
        const t = [h[2] * cp, h[2] * sp, -sh];
        const bi = [-sp, cp, 0];
        const dd = [dot(l, t), dot(l, bi), dot(l, h)];
        const sd = hyp(dd[0], dd[1]);
        const pd = sd > 0 ? atan2(dd[1], dd[0]) : 0;
        c = [th, atan2(sd, dd[2]), pd];
        break;
      }
      case "cartesian":
        c = [l0[0], l0[1], l0[2], v0[0], v0[1], v0[2]];
        break;
      default:
        throw new Error("unknown parametrization " + param);
    }
    return [c, l0, v0];
  }

  // model.rs ChannelTerms::new: the union of P's and Q's terms, grouped by
  // their first-dimension degree (stable), with (a_k, b_k) per term.
  function channelTerms(ch) {
    const key = (k) => k.join(",");
    const p = ch.p.indices, q = ch.q.indices;
    const prefix = (a, b) => b.length <= a.length && b.every((k, i) => key(k) === key(a[i]));
    let union = prefix(q, p) ? q.slice() : p.slice();
    if (!prefix(q, p) && !prefix(p, q)) {
      const known = new Set(p.map(key));
      for (const k of q) if (!known.has(key(k))) union.push(k);
    }
    const position = new Map();
    union.forEach((k, i) => { if (!position.has(key(k))) position.set(key(k), i); });
    // HashMap::collect keeps the last index of a repeated key.
    union.forEach((k, i) => position.set(key(k), i));
    const coeffs = union.map(() => [0, 0]);
    [ch.p, ch.q].forEach((poly, side) => {
      poly.indices.forEach((k, i) => { coeffs[position.get(key(k))][side] += poly.coeffs[i]; });
    });
    const degree = (k, j) => (j < k.length ? Math.min(k[j], MAX_DEGREE) : 0);
    const order = union.map((_, i) => i);
    order.sort((a, b) => degree(union[a], 0) - degree(union[b], 0) || a - b);
    const groups = [];
    order.forEach((i, n) => {
      const k0 = degree(union[i], 0);
      if (groups.length && groups[groups.length - 1].k0 === k0) groups[groups.length - 1].end = n + 1;
      else groups.push({ k0, end: n + 1 });
    });
    const dim = union.length ? union[0].length : 1;
    const degrees = order.map((i) => { const d = []; for (let j = 1; j < dim; j++) d.push(degree(union[i], j)); return d; });
    return { groups, degrees, coeffs: order.map((i) => coeffs[i]) };
  }

  // model.rs basis_row: p_0(u) .. p_n(u).
  function basisRow(basis, u, n) {
    const row = new Array(Math.max(n + 1, 2)).fill(1);
    row[1] = u;
    if (basis === "chebyshev") {
      const twoU = u * 2;
      for (let k = 2; k <= n; k++) row[k] = twoU * row[k - 1] - row[k - 2];
    } else if (basis === "legendre") {
      for (let k = 2; k <= n; k++) row[k] = (u * (2 * k - 1) * row[k - 1] - row[k - 2] * (k - 1)) / k;
    } else if (basis === "monomial") {
      for (let k = 2; k <= n; k++) row[k] = row[k - 1] * u;
    } else {
      throw new Error("unknown basis " + basis);
    }
    return row;
  }

  // A model file (JSON, docs/format.md) made ready to evaluate.
  function Model(file) {
    if (file.format !== "ratbrdf-model" || file.version !== 1) throw new Error("not a ratbrdf model (version 1)");
    this.file = file;
    this.param = file.parametrization;
    this.basis = file.basis;
    this.prefactor = file.prefactor;
    this.cosineData = file.output === "inv-steradian-cosine-factor";
    this.dim = file.domain_min.length;
    this.axes = file.domain_min.map((lo, j) => {
      const w = file.domain_max[j] - lo;
      return w > 0 ? [lo, 2 / w, -1] : [lo, 0, 0];
    });
    this.deg = new Array(this.dim).fill(0);
    for (const ch of file.channels) {
      for (const poly of [ch.p, ch.q]) {
        for (const k of poly.indices) k.forEach((d, j) => { this.deg[j] = Math.max(this.deg[j], Math.min(d, MAX_DEGREE)); });
      }
    }
    this.channels = file.channels.map(channelTerms);
    this.names = file.channels.map((c) => c.name);
  }

  // Evaluator::map_lanes for one pair: coordinates, prefactor, cos_o, above.
  Model.prototype.map = function (wi, wo) {
    let above = wi[2] > 0 && wo[2] > 0;
    let [x, ln, vn, ok] = coordsFast(this.param, wi, wo);
    if (above && !ok) [x, ln, vn] = coordsCareful(this.param, wi, wo);
    const pos = (t) => (t > 0 ? t : 0);
    let c;
    if (this.prefactor === "none") c = 1;
    else if (this.prefactor === "cos-v") c = pos(vn[2]);
    else if (this.prefactor === "cos-l-cos-v") c = pos(ln[2]) * pos(vn[2]);
    else throw new Error("unknown prefactor " + this.prefactor);
    above = above && ln[2] > 0 && vn[2] > 0;
    return { x, c, cosO: vn[2], above };
  };

  // Evaluator::parts_lanes: (P, Q) at coordinates x.
  Model.prototype.parts = function (ch, x) {
    const rows = [];
    for (let j = 0; j < this.dim; j++) {
      const [min, scale, shift] = this.axes[j];
      let u = (x[j] - min) * scale + shift;
      u = u > -1 ? u : -1;
      u = u < 1 ? u : 1;
      rows.push(basisRow(this.basis, u, this.deg[j]));
    }
    const terms = this.channels[ch];
    const inner = (k) => {
      if (this.dim <= 1) return 1;
      let v = rows[1][k[0]];
      for (let j = 2; j < this.dim; j++) v = v * rows[j][k[j - 1]];
      return v;
    };
    let p = 0, q = 0, start = 0;
    for (const g of terms.groups) {
      const deg = terms.degrees, cf = terms.coeffs;
      let sp = 0, sq = 0, i = start;
      if ((g.end - start) % 2 === 1) {
        const v = inner(deg[i]);
        sp = v * cf[i][0];
        sq = v * cf[i][1];
        i++;
      }
      for (; i + 1 < g.end; i += 2) {
        const v0 = inner(deg[i]), v1 = inner(deg[i + 1]);
        sp = sp + (v0 * cf[i][0] + v1 * cf[i + 1][0]);
        sq = sq + (v0 * cf[i][1] + v1 * cf[i + 1][1]);
      }
      start = g.end;
      const f = rows[0][g.k0];
      p = p + f * sp;
      q = q + f * sq;
    }
    return [p, q];
  };

  // Evaluator::channel_lanes: f_r (cosWeighted false) or f_r cos(theta_o).
  Model.prototype.value = function (m, ch, cosWeighted) {
    if (!m.above) return 0;
    const [p, q] = this.parts(ch, m.x);
    const f = (m.c * p) / q;
    if (this.cosineData === cosWeighted) return f;
    return cosWeighted ? f * m.cosO : f / m.cosO;
  };

  // True when the pair's coordinates lie in the domain box the model was
  // fitted on (outside it the evaluator clamps: the value is extrapolated).
  Model.prototype.inDomain = function (wi, wo) {
    const m = this.map(wi, wo);
    if (!m.above) return true;
    const f = this.file;
    for (let j = 0; j < this.dim; j++) {
      const lo = f.domain_min[j], hi = f.domain_max[j], slack = 1e-9 * (hi - lo);
      if (!(m.x[j] >= lo - slack && m.x[j] <= hi + slack)) return false;
    }
    return true;
  };

  // Evaluator::eval: f_r(wi, wo), 0 below the surface.
  Model.prototype.eval = function (ch, wi, wo) { return this.value(this.map(wi, wo), ch, false); };
  // Evaluator::eval_cos: f_r(wi, wo) cos(theta_o).
  Model.prototype.evalCos = function (ch, wi, wo) { return this.value(this.map(wi, wo), ch, true); };
  // The fitted function (what the data held): eval_cos for cosine-weighted data, else eval.
  Model.prototype.fitted = function (ch, wi, wo) { return this.value(this.map(wi, wo), ch, this.cosineData); };
  // Every channel of one pair, the map computed once (Evaluator::eval_channels).
  Model.prototype.channelsAt = function (wi, wo, cosWeighted, out) {
    const m = this.map(wi, wo);
    for (let c = 0; c < this.channels.length; c++) out[c] = this.value(m, c, cosWeighted);
    return out;
  };

  return { Model, atan2 };
})();
