// aeroswarm show viewer: plain WebGL2, no libraries. Data comes from the JSON block the
// generator (crates/viz/src/viewer.rs) embeds; positions are computed per frame and streamed
// into one GPU buffer, so 20,000 drones are one draw call. World frame ENU, metres, seconds.
"use strict";
(() => {
  const D = JSON.parse(document.getElementById("data").textContent);
  const N = D.drones;
  const $ = (id) => document.getElementById(id);
  const bytes = (b64) => {
    const s = atob(b64);
    const u = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    return u;
  };

  // ---- motion: where drone d is at time t -------------------------------------------------
  const M = D.motion;
  let posAt; // (t, out Float32Array(3N)) fills every drone
  let posOf; // (d, t, out, o) one drone, no state
  if (M.kind === "plan") {
    // Rest-to-rest quintic blends, as trajectories.json defines them.
    const off = new Uint32Array(bytes(M.offsets).buffer);
    const seg = new Float32Array(bytes(M.segments).buffer);
    const cursor = new Uint32Array(N);
    // Turning segments (moving holds): p0 + d·s + (cos Θs − 1)·u + sin Θs·w.
    const turnIdx = new Uint32Array(bytes(M.turns).buffer);
    const arcs = new Float32Array(bytes(M.arcs).buffer);
    const arcOf = new Int32Array(seg.length / 8).fill(-1);
    turnIdx.forEach((k, i) => { arcOf[k] = 10 * i; });
    const blend = (k, t, out, o) => {
      let u = (t - seg[k]) / seg[k + 1];
      u = u < 0 ? 0 : u > 1 ? 1 : u;
      const s = u * u * u * (10 - 15 * u + 6 * u * u);
      const r = arcOf[k / 8];
      if (r >= 0) {
        const c = Math.cos(arcs[r + 9] * s) - 1, n = Math.sin(arcs[r + 9] * s);
        for (let a = 0; a < 3; a++) {
          out[o + a] = seg[k + 2 + a] + arcs[r + a] * s + arcs[r + 3 + a] * c + arcs[r + 6 + a] * n;
        }
        return;
      }
      for (let a = 0; a < 3; a++) out[o + a] = seg[k + 2 + a] + (seg[k + 5 + a] - seg[k + 2 + a]) * s;
    };
    // The first segment that ends at or after t (the last one after the end).
    const find = (d, t, i) => {
      const a = off[d], b = off[d + 1];
      i = Math.min(Math.max(i, a), b - 1);
      while (i > a && t <= seg[8 * (i - 1)] + seg[8 * (i - 1) + 1]) i--;
      while (i < b - 1 && t > seg[8 * i] + seg[8 * i + 1]) i++;
      return i;
    };
    posAt = (t, out) => {
      for (let d = 0; d < N; d++) {
        const i = find(d, t, cursor[d]);
        cursor[d] = i;
        blend(8 * i, t, out, 3 * d);
      }
    };
    posOf = (d, t, out, o) => blend(8 * find(d, t, cursor[d]), t, out, o);
  } else {
    // Key frames quantised to 16 bits over the show's box; linear in between.
    const T = M.times;
    const q = new Uint16Array(bytes(M.positions).buffer);
    const frame = (t) => {
      let lo = 0, hi = T.length - 1;
      if (t <= T[0]) return [0, 0, 0];
      if (t >= T[hi]) return [hi, hi, 0];
      while (hi - lo > 1) { const m = (lo + hi) >> 1; if (T[m] <= t) lo = m; else hi = m; }
      return [lo, hi, (t - T[lo]) / (T[hi] - T[lo])];
    };
    const one = (k0, k1, w, d, out, o) => {
      for (let a = 0; a < 3; a++) {
        const v0 = q[3 * (k0 * N + d) + a], v1 = q[3 * (k1 * N + d) + a];
        out[o + a] = M.origin[a] + M.scale[a] * (v0 + (v1 - v0) * w);
      }
    };
    posAt = (t, out) => { const [k0, k1, w] = frame(t); for (let d = 0; d < N; d++) one(k0, k1, w, d, out, 3 * d); };
    posOf = (d, t, out, o) => { const [k0, k1, w] = frame(t); one(k0, k1, w, d, out, o); };
  }

  // ---- colours: each formation's, switched when it starts ---------------------------------
  const colors = bytes(D.colors);
  const before = new Uint8Array(3 * N).fill(200);
  const phaseAt = (t) => {
    let k = -1;
    for (let i = 0; i < D.phases.length; i++) if (D.phases[i].start <= t + 1e-9) k = i;
    return k;
  };
  const colorsOf = (k) => (k < 0 ? before : colors.subarray(3 * N * k, 3 * N * (k + 1)));
  // With light tracks (lights.json): each drone's key in force at t, faded to the next when it
  // says so (the same rule as `Lights::color_at`); black (off) drawn dim grey.
  const L = D.lights && {
    off: new Uint32Array(bytes(D.lights.offsets).buffer),
    t: new Float64Array(bytes(D.lights.t).buffer),
    rgb: bytes(D.lights.rgb),
    fade: bytes(D.lights.fade),
  };
  const lit = new Uint8Array(3 * N);
  let lastShown = null;
  // A mixed fleet: each drone's type, drawn at its type's size and, on demand, in its colour.
  const VT = D.vehicles && (() => {
    const of = new Uint16Array(bytes(D.vehicles.of_drone).buffer);
    const size = new Float32Array(N).map((_, d) => D.vehicles.sizes[of[d]]);
    const rgb = new Uint8Array(3 * N).map((_, i) => D.vehicles.colors[of[(i / 3) | 0]][i % 3]);
    return { of, size, rgb };
  })();
  if (VT) {
    $("bytype-label").hidden = false;
    const box = $("types");
    box.hidden = false;
    D.vehicles.names.forEach((name, k) => {
      const count = VT.of.reduce((c, x) => c + (x === k ? 1 : 0), 0);
      const [r, g, b] = D.vehicles.colors[k];
      const item = document.createElement("span");
      item.className = "type";
      item.innerHTML = `<i style="background:rgb(${r},${g},${b})"></i>`;
      item.append(`${name} × ${count}`);
      box.append(item);
    });
    $("bytype").addEventListener("change", () => { lastPhase = -2; draw(); });
  }
  const lightsAt = (t) => {
    for (let d = 0; d < N; d++) {
      let lo = L.off[d], hi = L.off[d + 1];
      const end = hi;
      while (lo < hi) { const m = (lo + hi) >> 1; if (L.t[m] <= t) lo = m + 1; else hi = m; }
      const k = lo - 1;
      for (let a = 0; a < 3; a++) {
        let c = 0;
        if (k >= L.off[d]) {
          c = L.rgb[3 * k + a];
          if (L.fade[k] && k + 1 < end && L.t[k + 1] > L.t[k]) {
            const w = (t - L.t[k]) / (L.t[k + 1] - L.t[k]);
            c = Math.round(c + (L.rgb[3 * (k + 1) + a] - c) * Math.min(1, Math.max(0, w)));
          }
        }
        lit[3 * d + a] = c;
      }
      if (!lit[3 * d] && !lit[3 * d + 1] && !lit[3 * d + 2]) lit.set([70, 70, 78], 3 * d);
    }
    return lit;
  };

  // ---- headings: each drone's yaw (rad, ENU), the plan's rest-to-rest blends ----------------
  const Y = D.yaw && {
    off: new Uint32Array(bytes(D.yaw.offsets).buffer),
    p: new Float32Array(bytes(D.yaw.pieces).buffer),
  };
  const yawOf = (d, t) => {
    let lo = Y.off[d], hi = Y.off[d + 1] - 1;
    while (lo < hi) { const m = (lo + hi) >> 1; if (Y.p[4 * m] + Y.p[4 * m + 1] < t) lo = m + 1; else hi = m; }
    const k = 4 * lo;
    let u = (t - Y.p[k]) / Y.p[k + 1];
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    return Y.p[k + 2] + (Y.p[k + 3] - Y.p[k + 2]) * u * u * u * (10 - 15 * u + 6 * u * u);
  };
  const yaws = new Float32Array(N);

  // ---- GL ---------------------------------------------------------------------------------
  const canvas = $("view");
  const gl = canvas.getContext("webgl2", { antialias: true });
  if (!gl) {
    $("err").textContent = "This browser has no WebGL2: the viewer cannot draw.";
    return;
  }
  const compile = (vs, fs) => {
    const p = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const s = gl.createShader(type);
      gl.shaderSource(s, "#version 300 es\nprecision highp float;\n" + src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      gl.attachShader(p, s);
    }
    gl.bindAttribLocation(p, 0, "a_pos");
    gl.bindAttribLocation(p, 1, "a_col");
    gl.bindAttribLocation(p, 2, "a_size");
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    return p;
  };
  const points = compile(
    `in vec3 a_pos; in vec3 a_col; in float a_size; uniform mat4 u_mvp; uniform float u_size;
     out vec3 v_col;
     void main() { vec4 p = u_mvp * vec4(a_pos, 1.0); gl_Position = p;
       gl_PointSize = clamp(u_size * a_size / p.w, 2.0, 80.0); v_col = a_col; }`,
    `in vec3 v_col; out vec4 o;
     void main() { vec2 c = gl_PointCoord * 2.0 - 1.0; float r = dot(c, c); if (r > 1.0) discard;
       o = vec4(v_col * (1.0 - 0.3 * r), 1.0); }`);
  const lines = compile(
    `in vec3 a_pos; in vec3 a_col; uniform mat4 u_mvp; out vec3 v_col;
     void main() { gl_Position = u_mvp * vec4(a_pos, 1.0); v_col = a_col; }`,
    `in vec3 v_col; out vec4 o; void main() { o = vec4(v_col, 1.0); }`);

  // One vertex array per thing drawn: positions (float) and colours (normalised bytes).
  const mesh = (n) => {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const pos = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, pos);
    gl.bufferData(gl.ARRAY_BUFFER, 12 * n, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    const col = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, col);
    gl.bufferData(gl.ARRAY_BUFFER, 3 * n, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.UNSIGNED_BYTE, true, 0, 0);
    gl.bindVertexArray(null);
    return { vao, pos, col, n, count: 0,
      set(p, c) {
        gl.bindBuffer(gl.ARRAY_BUFFER, this.pos); gl.bufferSubData(gl.ARRAY_BUFFER, 0, p);
        if (c) { gl.bindBuffer(gl.ARRAY_BUFFER, this.col); gl.bufferSubData(gl.ARRAY_BUFFER, 0, c); }
        this.count = p.length / 3;
      } };
  };

  const [lo, hi] = D.bounds;
  const centre = [0, 1, 2].map((a) => (lo[a] + hi[a]) / 2);
  const extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1);

  // Ground grid at the show's floor, lines every `step` metres, and the ENU axes.
  const ground = D.ground_z_m ?? lo[2];
  const grid = (() => {
    const step = Math.pow(10, Math.floor(Math.log10(extent / 2)));
    const p = [], c = [];
    const x0 = Math.floor(lo[0] / step) * step, x1 = Math.ceil(hi[0] / step) * step;
    const y0 = Math.floor(lo[1] / step) * step, y1 = Math.ceil(hi[1] / step) * step;
    const line = (a, b, col) => { p.push(...a, ...b); c.push(...col, ...col); };
    for (let x = x0; x <= x1 + 1e-9; x += step) line([x, y0, ground], [x, y1, ground], [40, 46, 64]);
    for (let y = y0; y <= y1 + 1e-9; y += step) line([x0, y, ground], [x1, y, ground], [40, 46, 64]);
    const o = [x0, y0, ground];
    line(o, [x0 + step, y0, ground], [230, 70, 70]);
    line(o, [x0, y0 + step, ground], [70, 210, 90]);
    line(o, [x0, y0, ground + step], [80, 130, 255]);
    const m = mesh(p.length / 3);
    m.set(new Float32Array(p), new Uint8Array(c));
    return m;
  })();

  const drones = mesh(N);
  // Each drone's dot size (a mixed fleet's types differ; 1 otherwise): an attribute of the
  // drones' vertex array only, the other point meshes keep the constant 1.
  {
    gl.bindVertexArray(drones.vao);
    const b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, VT ? VT.size : new Float32Array(N).fill(1), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(2);
    gl.vertexAttribPointer(2, 1, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
  }
  gl.vertexAttrib1f(2, 1);
  const pos = new Float32Array(3 * N);
  const TRAIL_DRONES = 4000, TRAIL_STEPS = 16, TRAIL_DT = 0.25;
  const trailStride = Math.max(1, Math.ceil(N / TRAIL_DRONES));
  const trailCount = Math.ceil(N / trailStride);
  const trails = mesh(trailCount * TRAIL_STEPS * 2);
  const trailPos = new Float32Array(trailCount * TRAIL_STEPS * 6);
  const trailCol = new Uint8Array(trailCount * TRAIL_STEPS * 6);
  const pair = mesh(4);
  // Heading ticks (a line from each drone the way it faces) and the no-fly volumes' edges.
  const ticks = Y ? mesh(2 * N) : null;
  const tickPos = Y ? new Float32Array(6 * N) : null;
  const tickCol = Y ? new Uint8Array(6 * N) : null;
  const volumes = D.volumes ? (() => {
    const p = new Float32Array(bytes(D.volumes).buffer);
    const m = mesh(p.length / 3);
    m.set(p, new Uint8Array(p.length).map((_, i) => [235, 90, 60][i % 3]));
    return m;
  })() : null;

  // ---- camera: orbit about a target, z up -------------------------------------------------
  const cam = { target: centre.slice(), dist: extent * 1.6, az: -0.9, el: 0.45 };
  const mul = (a, b) => {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k]; o[c * 4 + r] = s;
    }
    return o;
  };
  const eye = () => [0, 1, 2].map((a) => cam.target[a] + cam.dist * [
    Math.cos(cam.el) * Math.cos(cam.az), Math.cos(cam.el) * Math.sin(cam.az), Math.sin(cam.el)][a]);
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const l = Math.hypot(...a) || 1; return a.map((v) => v / l); };
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const basis = () => {
    const e = eye(), f = norm(sub(cam.target, e)), s = norm(cross(f, [0, 0, 1])), u = cross(s, f);
    return { e, f, s, u };
  };
  const fov = Math.PI / 4;
  const mvp = () => {
    const { e, f, s, u } = basis();
    const view = new Float32Array([s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0,
      -dot(s, e), -dot(u, e), dot(f, e), 1]);
    const aspect = canvas.width / Math.max(1, canvas.height);
    const n = cam.dist / 200, fa = cam.dist * 20, t = 1 / Math.tan(fov / 2);
    const proj = new Float32Array([t / aspect, 0, 0, 0, 0, t, 0, 0, 0, 0, (fa + n) / (n - fa), -1,
      0, 0, (2 * fa * n) / (n - fa), 0]);
    return mul(proj, view);
  };

  // ---- state ------------------------------------------------------------------------------
  let t = 0, playing = false, speed = 1, selected = null, lastPhase = -2, frames = 0;
  // The selected pair's clearance at the picked time (< 1: inside the separation, drawn red).
  let selectedClearance = Infinity;
  const violating = () => selected !== null && selectedClearance < 1;
  const duration = D.duration;
  const curve = D.curve;
  const H = D.separation.horizontal_m, V = D.separation.vertical_m, sphere = H === V;
  // What the curve plots: the centre distance for a sphere; for a downwash ellipsoid the
  // distance with heights scaled by H/V (clearance × H), which the horizontal limit H measures,
  // so a pair one above the other inside the ellipsoid falls below the line.
  // A mixed fleet is plotted the same way: each pair's clearance in its own separation, times H.
  const plotted = curve.c.map((c, i) =>
    (Number.isFinite(c) ? (sphere && !D.vehicles ? curve.d[i] : c * H) : null));
  const separationText = sphere ? `${H} m` : `${H} m horizontal, ${V} m vertical`;

  const draw = () => {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.round(canvas.clientWidth * dpr), h = Math.round(canvas.clientHeight * dpr);
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    posAt(t, pos);
    const k = phaseAt(t);
    const shown = VT && $("bytype").checked ? VT.rgb : L ? lightsAt(t) : colorsOf(k);
    lastShown = shown;
    drones.set(pos, L || k !== lastPhase || (VT && $("bytype").checked) ? shown : null);
    lastPhase = k;
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(10 / 255, 12 / 255, 20 / 255, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const m = mvp();
    gl.useProgram(lines);
    gl.uniformMatrix4fv(gl.getUniformLocation(lines, "u_mvp"), false, m);
    gl.bindVertexArray(grid.vao);
    gl.drawArrays(gl.LINES, 0, grid.count);
    if (volumes) {
      gl.bindVertexArray(volumes.vao);
      gl.drawArrays(gl.LINES, 0, volumes.count);
    }
    if (Y) {
      // A tick 0.8 separations long from each drone, the way it faces, in its colour.
      const len = 0.8 * H;
      for (let d = 0; d < N; d++) {
        const y = yawOf(d, t);
        yaws[d] = y;
        for (let a = 0; a < 3; a++) tickPos[6 * d + a] = pos[3 * d + a];
        tickPos[6 * d + 3] = pos[3 * d] + len * Math.cos(y);
        tickPos[6 * d + 4] = pos[3 * d + 1] + len * Math.sin(y);
        tickPos[6 * d + 5] = pos[3 * d + 2];
        for (let a = 0; a < 3; a++) tickCol[6 * d + a] = tickCol[6 * d + 3 + a] = shown[3 * d + a];
      }
      ticks.set(tickPos, tickCol);
      gl.bindVertexArray(ticks.vao);
      gl.drawArrays(gl.LINES, 0, 2 * N);
    }
    if ($("trails").checked) {
      const c = shown;
      let v = 0;
      for (let d = 0; d < N; d += trailStride) {
        for (let j = 0; j < TRAIL_STEPS; j++) {
          posOf(d, Math.max(0, t - j * TRAIL_DT), trailPos, 6 * v);
          posOf(d, Math.max(0, t - (j + 1) * TRAIL_DT), trailPos, 6 * v + 3);
          const f = 0.7 * (1 - j / TRAIL_STEPS);
          for (let a = 0; a < 3; a++) trailCol[6 * v + a] = trailCol[6 * v + 3 + a] = c[3 * d + a] * f;
          v++;
        }
      }
      trails.set(trailPos.subarray(0, 6 * v), trailCol);
      gl.bindVertexArray(trails.vao);
      gl.drawArrays(gl.LINES, 0, 2 * v);
    }
    gl.useProgram(points);
    gl.uniformMatrix4fv(gl.getUniformLocation(points, "u_mvp"), false, m);
    // A dot about half the separation across, in pixels at unit depth.
    const px = (canvas.height / 2) / Math.tan(fov / 2) * 0.5 * H;
    gl.uniform1f(gl.getUniformLocation(points, "u_size"), px);
    gl.bindVertexArray(drones.vao);
    gl.drawArrays(gl.POINTS, 0, N);
    if (selected) {
      const [a, b] = selected;
      const p = new Float32Array([...pos.subarray(3 * a, 3 * a + 3), ...pos.subarray(3 * b, 3 * b + 3)]);
      // Yellow for a pair that keeps the separation, red for one inside it.
      const rgb = violating() ? [255, 40, 40] : [255, 210, 60];
      pair.set(p, new Uint8Array([...rgb, ...rgb]));
      gl.disable(gl.DEPTH_TEST);
      gl.uniform1f(gl.getUniformLocation(points, "u_size"), px * 2);
      gl.bindVertexArray(pair.vao);
      gl.drawArrays(gl.POINTS, 0, 2);
      gl.useProgram(lines);
      gl.drawArrays(gl.LINES, 0, 2);
    }
    gl.bindVertexArray(null);
    frames++;
    hud(k);
  };

  // ---- panels -----------------------------------------------------------------------------
  $("title").textContent = D.name || "aeroswarm show";
  const hud = (k) => {
    $("time").textContent = `t = ${t.toFixed(2)} s / ${duration.toFixed(1)} s`;
    $("phase").textContent = k < 0 ? "before the first formation"
      : `formation ${k + 1}/${D.phases.length}: ${D.phases[k].name}`;
    $("timeline").value = t;
    drawCurve();
  };
  const timeline = $("timeline");
  timeline.max = duration;
  D.phases.forEach((p, i) => {
    const s = document.createElement("span");
    s.textContent = p.name;
    s.style.left = `${(100 * p.start) / duration}%`;
    s.style.top = `${(i % 3) * 13}px`;
    $("names").appendChild(s);
  });

  const sep = $("sep"), sg = sep.getContext("2d");
  const finite = plotted.filter(Number.isFinite);
  const dmax = Math.max(H * 1.5, ...finite) * 1.05;
  let lowest = -1;
  curve.c.forEach((c, i) => { if (Number.isFinite(c) && (lowest < 0 || c < curve.c[lowest])) lowest = i; });
  const box = { l: 40, r: 10, t: 22, b: 24 };
  const cx = (tt) => box.l + ((sep.width - box.l - box.r) * tt) / duration;
  const cy = (d) => sep.height - box.b - ((sep.height - box.t - box.b) * d) / dmax;
  const drawCurve = () => {
    sg.fillStyle = "#12151f"; sg.fillRect(0, 0, sep.width, sep.height);
    sg.fillStyle = "#a9aec2"; sg.font = "11px system-ui, sans-serif";
    sg.fillText(sphere ? "minimum separation (m)" : `minimum separation (m, heights ×${(H / V).toFixed(2)} for downwash)`, box.l, 14);
    sg.strokeStyle = "#343a4f"; sg.beginPath();
    sg.moveTo(box.l, box.t); sg.lineTo(box.l, sep.height - box.b); sg.lineTo(sep.width - box.r, sep.height - box.b);
    sg.stroke();
    for (const v of [0, H, dmax / 1.05]) {
      sg.fillText(v.toFixed(1), 4, cy(v) + 4);
    }
    sg.fillText(`${duration.toFixed(0)} s`, sep.width - box.r - 28, sep.height - 8);
    sg.strokeStyle = "#dc1e28"; sg.setLineDash([6, 4]); sg.beginPath();
    sg.moveTo(box.l, cy(H)); sg.lineTo(sep.width - box.r, cy(H)); sg.stroke();
    sg.setLineDash([]);
    sg.strokeStyle = "#e6e6ee"; sg.beginPath();
    let pen = false;
    curve.t.forEach((tt, i) => {
      const d = plotted[i];
      if (!Number.isFinite(d)) { pen = false; return; }
      if (pen) sg.lineTo(cx(tt), cy(d)); else sg.moveTo(cx(tt), cy(d));
      pen = true;
    });
    sg.stroke();
    if (lowest >= 0) {
      sg.fillStyle = "#ff5060"; sg.beginPath();
      sg.arc(cx(curve.t[lowest]), cy(plotted[lowest]), 4, 0, 2 * Math.PI); sg.fill();
    }
    sg.strokeStyle = "#ffcf5a"; sg.beginPath(); sg.moveTo(cx(t), box.t); sg.lineTo(cx(t), sep.height - box.b); sg.stroke();
  };
  // Canvas pixels of curve point i, in page coordinates (for clicks and the test hook).
  const curveXY = (i) => {
    const r = sep.getBoundingClientRect();
    return [r.left + (cx(curve.t[i]) * r.width) / sep.width, r.top + (cy(plotted[i]) * r.height) / sep.height];
  };
  // The separation a pair keeps: the show's, or in a mixed fleet the larger of its two types'
  // on each axis, named with the types.
  const pairSeparationText = (a, b) => {
    if (!VT) return separationText;
    const [sa, sb] = [D.vehicles.separations[VT.of[a]], D.vehicles.separations[VT.of[b]]];
    const h = Math.max(sa[0], sb[0]), v = Math.max(sa[1], sb[1]);
    const names = `${D.vehicles.names[VT.of[a]]}–${D.vehicles.names[VT.of[b]]}`;
    return (h === v ? `${h} m` : `${h} m horizontal, ${v} m vertical`) + `, ${names}`;
  };
  const choose = (i) => {
    seek(curve.t[i]);
    selected = [curve.a[i], curve.b[i]];
    selectedClearance = curve.c[i];
    $("pick").textContent = `closest pair: drones ${curve.a[i]} and ${curve.b[i]}, ` +
      `${curve.d[i].toFixed(3)} m at t = ${curve.t[i].toFixed(2)} s, clearance ${curve.c[i].toFixed(3)} ` +
      `(separation ${pairSeparationText(curve.a[i], curve.b[i])})` +
      (violating() ? ": INSIDE THE SEPARATION" : "");
    $("pick").style.color = violating() ? "#ff5060" : "";
    draw();
  };
  sep.addEventListener("click", (ev) => {
    // The nearest drawn point to the click; the lowest point wins within 10 px.
    let best = -1, bd = Infinity;
    curve.t.forEach((_, i) => {
      if (!Number.isFinite(plotted[i])) return;
      const [x, y] = curveXY(i);
      const dd = Math.hypot(x - ev.clientX, y - ev.clientY) - (i === lowest ? 10 : 0);
      if (dd < bd) { bd = dd; best = i; }
    });
    if (best >= 0) choose(best);
  });

  // ---- controls ---------------------------------------------------------------------------
  const seek = (v) => { t = Math.min(Math.max(Number(v) || 0, 0), duration); };
  timeline.addEventListener("input", () => { playing = false; $("play").textContent = "▶ play"; seek(timeline.value); draw(); });
  const toggle = () => { playing = !playing; if (playing && t >= duration) t = 0; $("play").textContent = playing ? "❚❚ pause" : "▶ play"; };
  $("play").addEventListener("click", toggle);
  $("speed").addEventListener("change", (e) => { speed = Number(e.target.value); });
  $("trails").addEventListener("change", () => draw());
  window.addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); toggle(); } });
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const { s, u } = basis(), k = (cam.dist * 2 * Math.tan(fov / 2)) / canvas.clientHeight;
      for (let a = 0; a < 3; a++) cam.target[a] += (-dx * s[a] + dy * u[a]) * k;
    } else {
      cam.az -= dx * 0.006;
      cam.el = Math.min(1.5, Math.max(-0.2, cam.el + dy * 0.006));
    }
    if (!playing) draw();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    cam.dist = Math.min(extent * 20, Math.max(extent * 0.05, cam.dist * Math.exp(e.deltaY * 0.001)));
    if (!playing) draw();
  }, { passive: false });
  window.addEventListener("resize", () => draw());

  let last = performance.now();
  const tick = (now) => {
    const dt = Math.min(0.1, (now - last) / 1000);
    last = now;
    if (playing) {
      t += dt * speed;
      if (t >= duration) { t = duration; toggle(); }
      draw();
    }
    requestAnimationFrame(tick);
  };
  draw();
  requestAnimationFrame(tick);

  // ---- test hook: read back what the page shows -------------------------------------------
  window.__aeroswarm = {
    ready: true,
    drones: N,
    time: () => t,
    seek: (v) => { seek(v); draw(); },
    positions: () => Array.from(pos),
    // Each drone's heading as drawn (rad, ENU), or null without headings.
    headings: () => (Y ? Array.from(yaws) : null),
    // Edges of the no-fly volumes drawn.
    volumeEdges: () => (volumes ? volumes.count / 2 : 0),
    // The drones' colours as last drawn (r, g, b per drone).
    colors: () => Array.from(lastShown || []),
    // A mixed fleet's drawn dot size per drone and type per drone (null for one type), and
    // the switch to colour by type.
    sizes: () => (VT ? Array.from(VT.size) : null),
    types: () => (VT ? Array.from(VT.of) : null),
    colorByType: (on) => { $("bytype").checked = on; lastPhase = -2; draw(); },
    selected: () => selected,
    violating,
    pairColor: () => (violating() ? "red" : "yellow"),
    lowest: () => lowest,
    curveXY,
    frames: () => frames,
    // Pixels of the 3D view that differ from the background, read right after a draw.
    litPixels: () => {
      draw();
      const px = new Uint8Array(4 * canvas.width * canvas.height);
      gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
      let lit = 0;
      for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - 10) + Math.abs(px[i + 1] - 12) + Math.abs(px[i + 2] - 20) > 30) lit++;
      return lit;
    },
  };
})();
