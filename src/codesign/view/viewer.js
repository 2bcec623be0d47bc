// The hand viewer: a canvas-2D renderer of the data in <script id="hand-data">: flat-shaded
// triangles painted far to near, back faces culled but for two-sided meshes (the objects,
// whose thinning may turn a face over). It sets on <body>: data-status ("drawn" or
// "error: ..."), data-errors, data-view (hand or a grasp type), data-frame, data-triangles
// (drawn in the last picture), data-parts (parts with a triangle drawn: hand links and the
// object) and data-painted (its pixels that are not background, counted 0.1 s after the
// picture last changed), so that a headless browser can tell what it drew.
"use strict";
(function () {
  const body = document.body;
  body.dataset.errors = "0";
  window.addEventListener("error", (event) => {
    body.dataset.errors = String(Number(body.dataset.errors) + 1);
    body.dataset.status = "error: " + event.message;
  });

  const BACKGROUND = [244, 245, 247];
  const GRID = "#dadde3";
  const FOV = 45 * Math.PI / 180;
  const data = JSON.parse(document.getElementById("hand-data").textContent);

  // ---- decoding: base64 little-endian integers -> floats
  function bytes(text) {
    const raw = atob(text);
    const out = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
    return new DataView(out.buffer);
  }
  function int16s(text) {
    const view = bytes(text);
    const out = new Int16Array(view.byteLength / 2);
    for (let i = 0; i < out.length; i++) out[i] = view.getInt16(2 * i, true);
    return out;
  }
  function indices(text, wide) {
    const view = bytes(text);
    const size = wide ? 4 : 2;
    const out = new Uint32Array(view.byteLength / size);
    for (let i = 0; i < out.length; i++) {
      out[i] = wide ? view.getUint32(4 * i, true) : view.getUint16(2 * i, true);
    }
    return out;
  }
  function mesh(m) {
    const q = int16s(m.v);
    const v = new Float32Array(q.length);
    for (let i = 0; i < q.length; i++) v[i] = m.c[i % 3] + q[i] * m.s;
    return { name: m.name, rgb: m.rgb, v: v, f: indices(m.f, m.wide), twoSided: m.two_sided };
  }
  function poses(p) {  // flat (frames x parts x 7): position (m), quaternion (x, y, z, w)
    const q = int16s(p.q);
    const out = new Float32Array(q.length);
    for (let i = 0; i < q.length; i++) out[i] = i % 7 < 3 ? q[i] * p.s : q[i] / 32767;
    return out;
  }

  const hand = data.hand.map(mesh);
  const straight = poses(data.straight);
  const trials = data.trials.map((t) => Object.assign({}, t, {
    parts: hand.concat([mesh(t.object)]), track: poses(t.poses),
  }));

  // ---- camera: orbit about a target, z up
  const camera = { yaw: -0.9, pitch: 0.45, distance: 10, target: [0, 0, 0] };
  let home = Object.assign({}, camera);

  function basis() {
    const cp = Math.cos(camera.pitch), sp = Math.sin(camera.pitch);
    const back = [cp * Math.cos(camera.yaw), cp * Math.sin(camera.yaw), sp];
    const eye = camera.target.map((t, i) => t + camera.distance * back[i]);
    const fwd = back.map((b) => -b);
    const rl = Math.hypot(fwd[1], fwd[0]) || 1;
    const right = [fwd[1] / rl, -fwd[0] / rl, 0];
    const up = [right[1] * fwd[2] - right[2] * fwd[1], right[2] * fwd[0] - right[0] * fwd[2],
      right[0] * fwd[1] - right[1] * fwd[0]];
    return { eye: eye, fwd: fwd, right: right, up: up };
  }

  function fit(lo, hi) {
    camera.target = lo.map((l, i) => (l + hi[i]) / 2);
    const radius = Math.max(1e-3, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
    camera.distance = 1.15 * radius / Math.sin(FOV / 2);
    camera.yaw = -0.9;
    camera.pitch = 0.45;
    home = Object.assign({}, camera, { target: camera.target.slice() });
  }

  // ---- the painter
  let buffers = null;
  function buffer(n) {
    if (!buffers || buffers.depth.length < n) {
      buffers = { depth: new Float32Array(n), xy: new Float32Array(6 * n), colour: new Array(n),
        order: new Uint32Array(n) };
    }
    return buffers;
  }
  const styles = new Map();
  function style(rgb, light) {
    const level = Math.round(light * 48);
    const key = rgb.join() + "/" + level;
    if (!styles.has(key)) {
      const k = level / 48;
      styles.set(key, "rgb(" + rgb.map((c) => Math.round(255 * c * k)).join(",") + ")");
    }
    return styles.get(key);
  }

  function rotate(track, o, x, y, z, out) {  // quaternion at track[o + 3..6] applied to (x, y, z)
    const qx = track[o + 3], qy = track[o + 4], qz = track[o + 5], qw = track[o + 6];
    const tx = 2 * (qy * z - qz * y), ty = 2 * (qz * x - qx * z), tz = 2 * (qx * y - qy * x);
    out[0] = x + qw * tx + (qy * tz - qz * ty) + track[o];
    out[1] = y + qw * ty + (qz * tx - qx * tz) + track[o + 1];
    out[2] = z + qw * tz + (qx * ty - qy * tx) + track[o + 2];
  }

  function project(b, p, scale, cx, cy) {
    const dx = p[0] - b.eye[0], dy = p[1] - b.eye[1], dz = p[2] - b.eye[2];
    const depth = dx * b.fwd[0] + dy * b.fwd[1] + dz * b.fwd[2];
    const x = dx * b.right[0] + dy * b.right[1] + dz * b.right[2];
    const y = dx * b.up[0] + dy * b.up[1] + dz * b.up[2];
    return [cx + scale * x / depth, cy - scale * y / depth, depth];
  }

  function drawGrid(b, z, lo, hi, scale, cx, cy) {
    const span = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1e-3);
    const step = Math.pow(10, Math.floor(Math.log10(span / 2)));
    const x0 = Math.floor(lo[0] / step - 2) * step, x1 = Math.ceil(hi[0] / step + 2) * step;
    const y0 = Math.floor(lo[1] / step - 2) * step, y1 = Math.ceil(hi[1] / step + 2) * step;
    ctx.strokeStyle = GRID;
    ctx.lineWidth = 1;
    ctx.beginPath();
    const line = (a, c) => {
      const p = project(b, a, scale, cx, cy), q = project(b, c, scale, cx, cy);
      if (p[2] > 1e-3 && q[2] > 1e-3) { ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); }
    };
    for (let x = x0; x <= x1 + 1e-9; x += step) line([x, y0, z], [x, y1, z]);
    for (let y = y0; y <= y1 + 1e-9; y += step) line([x0, y, z], [x1, y, z]);
    ctx.stroke();
  }

  // Collect the visible triangles of every part at ``offset`` (parts x 7 floats) of ``track``;
  // [triangles, parts with at least one].
  function collect(parts, track, offset, b, scale, cx, cy) {
    const total = parts.reduce((n, p) => n + p.f.length / 3, 0);
    const buf = buffer(total);
    const light = b.fwd.map((f, i) => -0.75 * f + 0.55 * b.up[i] - 0.35 * b.right[i]);
    const ll = Math.hypot(light[0], light[1], light[2]);
    let n = 0, seen = 0;
    const w = [0, 0, 0];
    parts.forEach((part, k) => {
      const before = n;
      const o = offset + 7 * k, nv = part.v.length / 3;
      const world = new Float32Array(3 * nv), screen = new Float32Array(3 * nv);
      for (let i = 0; i < nv; i++) {
        rotate(track, o, part.v[3 * i], part.v[3 * i + 1], part.v[3 * i + 2], w);
        world.set(w, 3 * i);
        screen.set(project(b, w, scale, cx, cy), 3 * i);
      }
      for (let t = 0; t < part.f.length; t += 3) {
        const a = 3 * part.f[t], c = 3 * part.f[t + 1], d = 3 * part.f[t + 2];
        if (screen[a + 2] < 1e-3 || screen[c + 2] < 1e-3 || screen[d + 2] < 1e-3) continue;
        const ux = world[c] - world[a], uy = world[c + 1] - world[a + 1], uz = world[c + 2] - world[a + 2];
        const vx = world[d] - world[a], vy = world[d + 1] - world[a + 1], vz = world[d + 2] - world[a + 2];
        const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
        const facing = nx * (b.eye[0] - world[a]) + ny * (b.eye[1] - world[a + 1]) + nz * (b.eye[2] - world[a + 2]);
        if (facing <= 0 && !part.twoSided) continue;
        const nl = (facing < 0 ? -1 : 1) * (Math.hypot(nx, ny, nz) * ll || 1);
        const lit = 0.35 + 0.65 * Math.max(0, (nx * light[0] + ny * light[1] + nz * light[2]) / nl);
        buf.depth[n] = screen[a + 2] + screen[c + 2] + screen[d + 2];
        buf.xy.set([screen[a], screen[a + 1], screen[c], screen[c + 1], screen[d], screen[d + 1]], 6 * n);
        buf.colour[n] = style(part.rgb, lit);
        buf.order[n] = n;
        n++;
      }
      if (n > before) seen++;
    });
    return [n, seen];
  }

  // Paint the ``n`` collected triangles far to near, each grown by GROW pixels about its
  // centre so that neighbours overlap and no background shows along their shared edges.
  const GROW = 0.6;
  function paint(n) {
    const buf = buffers, xy = buf.xy;
    const order = Array.from(buf.order.subarray(0, n)).sort((i, j) => buf.depth[j] - buf.depth[i]);
    for (const i of order) {
      const o = 6 * i;
      const cx = (xy[o] + xy[o + 2] + xy[o + 4]) / 3, cy = (xy[o + 1] + xy[o + 3] + xy[o + 5]) / 3;
      ctx.beginPath();
      for (let k = 0; k < 6; k += 2) {
        const dx = xy[o + k] - cx, dy = xy[o + k + 1] - cy, d = Math.hypot(dx, dy) || 1;
        const x = xy[o + k] + GROW * dx / d, y = xy[o + k + 1] + GROW * dy / d;
        if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      }
      ctx.fillStyle = buf.colour[i];
      ctx.fill();
    }
  }

  function painted() {  // pixels far from the background
    const pixels = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
    let count = 0;
    for (let i = 0; i < pixels.length; i += 4) {
      if (Math.abs(pixels[i] - BACKGROUND[0]) > 48 || Math.abs(pixels[i + 1] - BACKGROUND[1]) > 48
          || Math.abs(pixels[i + 2] - BACKGROUND[2]) > 48) count++;
    }
    return count;
  }

  // ---- the page's state: the straight hand, or a trial at a frame
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const ui = {
    select: document.getElementById("choice"), play: document.getElementById("play"),
    scrub: document.getElementById("scrub"), time: document.getElementById("time"),
    outcome: document.getElementById("outcome"), speed: document.getElementById("speed"),
  };
  const state = { trial: null, frame: 0, playing: false, clock: 0, last: 0, lo: null, hi: null,
    ground: 0, counting: 0 };

  function bounds(parts, track, frames) {  // of every vertex over the frames
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    const w = [0, 0, 0];
    for (let f = 0; f < frames; f++) {
      parts.forEach((part, k) => {
        const o = 7 * (f * parts.length + k);
        for (let i = 0; i < part.v.length; i += 3) {
          rotate(track, o, part.v[i], part.v[i + 1], part.v[i + 2], w);
          for (let a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], w[a]); hi[a] = Math.max(hi[a], w[a]); }
        }
      });
    }
    return [lo, hi];
  }

  function render() {
    const w = canvas.width, h = canvas.height;
    ctx.fillStyle = "rgb(" + BACKGROUND.join(",") + ")";
    ctx.fillRect(0, 0, w, h);
    const b = basis(), scale = 0.5 * h / Math.tan(FOV / 2);
    drawGrid(b, state.ground, state.lo, state.hi, scale, w / 2, h / 2);
    const t = state.trial;
    const parts = t ? t.parts : hand, track = t ? t.track : straight;
    const [n, seen] = collect(parts, track, t ? 7 * parts.length * state.frame : 0, b, scale, w / 2, h / 2);
    paint(n);
    body.dataset.parts = String(seen);
    body.dataset.view = t ? t.grasp : "hand";
    body.dataset.frame = String(state.frame);
    body.dataset.triangles = String(n);
    clearTimeout(state.counting);  // count the pixels once the picture stays
    if (!state.playing) state.counting = setTimeout(() => { body.dataset.painted = String(painted()); }, 100);
    if (body.dataset.errors === "0") body.dataset.status = "drawn";
  }

  function showFrame() {
    const t = state.trial;
    ui.scrub.value = String(state.frame);
    const held = t.held === null ? "" : state.frame >= t.held ? "  (grasp schedule over: perturbations)" : "  (closing and transfer)";
    ui.time.textContent = (state.frame * t.dt).toFixed(2) + " s / " + ((t.frames - 1) * t.dt).toFixed(2) + " s" + held;
    render();
  }

  function choose(name, frame) {
    const t = trials.find((x) => x.grasp === name) || null;
    state.trial = t;
    state.playing = false;
    ui.play.textContent = "play";
    document.getElementById("controls").hidden = !t;
    ui.select.value = t ? t.grasp : "hand";
    if (!t) {
      const bb = bounds(hand, straight, 1);
      state.lo = bb[0]; state.hi = bb[1]; state.ground = bb[0][2];
      fit(bb[0], bb[1]);
      ui.outcome.textContent = "";
      render();
      return;
    }
    const bb = bounds(t.parts, t.track, t.frames);
    state.lo = bb[0]; state.hi = bb[1]; state.ground = bb[0][2];
    fit(bb[0], bb[1]);
    ui.scrub.max = String(t.frames - 1);
    state.frame = Math.max(0, Math.min(t.frames - 1, frame));
    state.clock = state.frame * t.dt;
    ui.outcome.textContent = t.task + ": " + (t.success ? "held through every perturbation" : "failed (" + (t.failure || "dropped") + ")");
    ui.outcome.className = t.success ? "success" : "failure";
    showFrame();
  }

  function fromHash() {
    const parts = decodeURIComponent(location.hash.slice(1)).split(":");
    const frame = parts[1] === "end" ? Infinity : Number(parts[1] || 0);
    choose(parts[0] || "hand", Number.isFinite(frame) || frame === Infinity ? frame : 0);
  }

  function tick(now) {
    if (!state.playing) return;
    const t = state.trial;
    state.clock += Math.min(0.1, (now - state.last) / 1000) * Number(ui.speed.value);
    state.last = now;
    state.frame = Math.min(t.frames - 1, Math.floor(state.clock / t.dt));
    if (state.frame === t.frames - 1) { state.playing = false; ui.play.textContent = "play"; }
    showFrame();
    if (state.playing) requestAnimationFrame(tick);
  }

  function togglePlay() {
    const t = state.trial;
    if (!t) return;
    state.playing = !state.playing;
    ui.play.textContent = state.playing ? "pause" : "play";
    if (state.playing) {
      if (state.frame >= t.frames - 1) { state.frame = 0; state.clock = 0; }
      state.last = performance.now();
      requestAnimationFrame(tick);
    } else {
      render();
    }
  }

  // ---- input: drag turns, shift-drag pans, wheel zooms, double-click resets
  function resize() {
    const ratio = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    canvas.height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (state.lo) render();
  }
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const b = basis(), k = camera.distance * 2 * Math.tan(FOV / 2) / canvas.clientHeight;
      camera.target = camera.target.map((t, i) => t - k * (dx * b.right[i] - dy * b.up[i]));
    } else {
      camera.yaw -= dx * 0.01;
      camera.pitch = Math.max(-1.55, Math.min(1.55, camera.pitch + dy * 0.01));
    }
    render();
  });
  canvas.addEventListener("pointerup", () => { drag = null; render(); });
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    camera.distance *= Math.exp(Math.max(-1, Math.min(1, e.deltaY / 300)));
    render();
  }, { passive: false });
  canvas.addEventListener("dblclick", () => { Object.assign(camera, home, { target: home.target.slice() }); render(); });
  ui.play.addEventListener("click", togglePlay);
  ui.scrub.addEventListener("input", () => {
    state.playing = false; ui.play.textContent = "play";
    state.frame = Number(ui.scrub.value); state.clock = state.frame * state.trial.dt;
    showFrame();
  });
  ui.select.addEventListener("change", () => { location.hash = ui.select.value; });
  window.addEventListener("hashchange", fromHash);
  window.addEventListener("resize", resize);
  window.addEventListener("keydown", (e) => {  // a focused control keeps its own keys
    if (e.key === " " && e.target === body) { e.preventDefault(); togglePlay(); }
    const step = { ArrowLeft: -1, ArrowRight: 1 }[e.key];
    if (step && state.trial && !["INPUT", "SELECT"].includes(e.target.tagName)) {
      state.playing = false; ui.play.textContent = "play";
      state.frame = Math.max(0, Math.min(state.trial.frames - 1, state.frame + step));
      state.clock = state.frame * state.trial.dt;
      showFrame();
    }
  });

  // ---- the page
  document.getElementById("title").textContent = data.title;
  document.getElementById("about").textContent = data.about.join("\n");
  trials.forEach((t) => {
    const option = document.createElement("option");
    option.value = t.grasp;
    option.textContent = t.grasp + ": " + t.task.split("/").pop() + (t.success ? " (held)" : " (failed)");
    ui.select.appendChild(option);
  });
  resize();
  fromHash();
})();
