// locoadapt replay page: decodes the inline trials, poses the MJCF bodies with MuJoCo's
// forward kinematics, draws the 3D view (three.js) and the plots that share the cursor.
// window.__replay is the page's state for tests (ready, firstFrameMs, seek, ...).
const R = (window.__replay = { ready: false, errors: [], firstFrameMs: null });
const $ = (id) => document.getElementById(id);

async function inflate(b64) {
  const bin = atob(b64.trim());
  const u8 = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
  const stream = new Blob([u8]).stream().pipeThrough(new DecompressionStream("deflate"));
  return await new Response(stream).arrayBuffer();
}

async function loadThree() {
  const text = async (id) => new TextDecoder().decode(await inflate($(id).textContent));
  const js = (src) => URL.createObjectURL(new Blob([src], { type: "text/javascript" }));
  const coreUrl = js(await text("three-core"));
  const mod = (await text("three-module")).split('"./three.core.min.js"').join(JSON.stringify(coreUrl));
  return await import(js(mod));
}

// ---------------------------------------------------------------- quaternions (w, x, y, z)
const qmul = (a, b) => [
  a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
  a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
  a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
  a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
];
const qnorm = (q) => { const n = Math.hypot(q[0], q[1], q[2], q[3]) || 1; return q.map((v) => v / n); };
function qrot(q, v) {
  const r = qmul(qmul(q, [0, v[0], v[1], v[2]]), [q[0], -q[1], -q[2], -q[3]]);
  return [r[1], r[2], r[3]];
}
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
function axisAngle(axis, angle) {
  const n = Math.hypot(axis[0], axis[1], axis[2]) || 1, s = Math.sin(angle / 2);
  return [Math.cos(angle / 2), (axis[0] / n) * s, (axis[1] / n) * s, (axis[2] / n) * s];
}
function rpyQuat(r, p, y) { // ZYX Tait-Bryan, as locoadapt.replay.recording.rpy_to_quat
  const cr = Math.cos(r / 2), sr = Math.sin(r / 2), cp = Math.cos(p / 2), sp = Math.sin(p / 2);
  const cy = Math.cos(y / 2), sy = Math.sin(y / 2);
  return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
          cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy];
}

// MuJoCo's mj_kinematics over the exported tree: world position and quaternion per body.
function kinematics(bodies, basePos, baseQuat, q) {
  const xpos = [], xquat = [];
  for (const b of bodies) {
    const pp = b.parent < 0 ? b.parent_pos : xpos[b.parent];
    const pq = b.parent < 0 ? b.parent_quat : xquat[b.parent];
    let pos = add(pp, qrot(pq, b.pos)), quat = qmul(pq, b.quat);
    for (const j of b.joints) {
      if (j.type === "free") { pos = basePos.slice(); quat = qnorm(baseQuat); continue; }
      const anchor = add(pos, qrot(quat, j.pos));
      const v = (j.column >= 0 ? q[j.column] : j.qpos0) - j.qpos0;
      quat = qnorm(qmul(quat, axisAngle(j.axis, v)));
      pos = sub(anchor, qrot(quat, j.pos));
    }
    xpos.push(pos); xquat.push(quat);
  }
  return { xpos, xquat };
}

// ---------------------------------------------------------------- data
function decodeTrials(meta, raw) {
  return meta.trials.map((t) => {
    const ch = {};
    for (const [name, c] of Object.entries(t.columns)) {
      const cols = [];
      for (let k = 0; k < c.cols; k++) {
        const out = new Float64Array(t.frames), base = c.offset + k * t.frames;
        let acc = 0;
        for (let i = 0; i < t.frames; i++) {
          acc = (acc + raw[base + i]) | 0;
          out[i] = acc === meta.missing ? NaN : acc * c.step;
        }
        cols.push(out);
      }
      ch[name] = cols;
    }
    const time = ch.time_s[0];
    const prog = ch.progress_m ? ch.progress_m[0] : null;
    let reach = null;                   // running maximum of the progress (distance alignment)
    if (prog) {
      reach = new Float64Array(t.frames);
      let m = -Infinity;
      for (let i = 0; i < t.frames; i++) { if (prog[i] > m) m = prog[i]; reach[i] = m; }
    }
    return { ...t, ch, time, prog, reach, duration: time[t.frames - 1] };
  });
}

function lowerBound(arr, x) { // first index with arr[i] >= x
  let lo = 0, hi = arr.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (arr[mid] < x) lo = mid + 1; else hi = mid; }
  return lo;
}

function frameAt(tr, t) { // index i and fraction a with time in [time[i], time[i + 1]]
  const n = tr.frames;
  if (t <= tr.time[0]) return [0, 0];
  if (t >= tr.time[n - 1]) return [n - 1, 0];
  const j = lowerBound(tr.time, t), i = Math.max(j - 1, 0);
  const span = tr.time[j] - tr.time[i];
  return [i, span > 0 ? (t - tr.time[i]) / span : 0];
}

function sample(cols, i, a) {
  return cols.map((c) => (a > 0 && i + 1 < c.length ? c[i] + a * (c[i + 1] - c[i]) : c[i]));
}

function poseAt(tr, t) {
  const [i, a] = frameAt(tr, t);
  const p = sample(tr.ch.body_pos, i, a), r = sample(tr.ch.rpy, i, a);
  return { pos: p, quat: rpyQuat(r[0], r[1], r[2]), q: sample(tr.ch.joint_pos, i, a) };
}

// ---------------------------------------------------------------- main
async function main() {
  const t0 = performance.now();
  const meta = JSON.parse($("replay-meta").textContent);
  const [THREE, rawBuf] = await Promise.all([loadThree(), inflate($("replay-data").textContent)]);
  const trialsAll = decodeTrials(meta, new Int32Array(rawBuf));
  const hash = new URLSearchParams(location.hash.slice(1));
  const only = hash.get("c");
  let trials = only ? trialsAll.filter((t) => only.split(",").includes(t.controller)) : trialsAll;
  if (!trials.length) trials = trialsAll;
  R.meta = meta;
  R.trials = trials;
  R.decodeMs = performance.now() - t0;
  const hasProgress = trials.every((t) => t.prog);
  if (!hasProgress) $("align").querySelector('option[value="distance"]').disabled = true;

  // ---- scene
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xdde3ea);
  const sky = new THREE.HemisphereLight(0xffffff, 0x667788, 1.6);
  const sun = new THREE.DirectionalLight(0xffffff, 1.8);
  sun.position.set(-3, -5, 8);
  for (const light of [sky, sun]) { light.layers.enableAll(); scene.add(light); }
  const color = (rgba) => new THREE.Color(rgba[0], rgba[1], rgba[2]);
  function checker(rgba) {
    const c = document.createElement("canvas");
    c.width = c.height = 64;
    const g = c.getContext("2d");             // MuJoCo's grid texture is not exported:
    g.fillStyle = "#b9bfc6"; g.fillRect(0, 0, 64, 64);   // a neutral 1 m checker
    g.fillStyle = "#cfd4d9"; g.fillRect(0, 0, 32, 32); g.fillRect(32, 32, 32, 32);
    void rgba;
    const tex = new THREE.CanvasTexture(c);
    tex.wrapS = tex.wrapT = THREE.RepeatWrapping;
    tex.colorSpace = THREE.SRGBColorSpace;
    return tex;
  }
  function geomMesh(g, tint) {
    const s = g.size;
    let geo;
    if (g.type === "box") geo = new THREE.BoxGeometry(2 * s[0], 2 * s[1], 2 * s[2]);
    else if (g.type === "sphere") geo = new THREE.SphereGeometry(s[0], 16, 12);
    else if (g.type === "ellipsoid") { geo = new THREE.SphereGeometry(1, 16, 12); geo.scale(s[0], s[1], s[2]); }
    else if (g.type === "capsule") { geo = new THREE.CapsuleGeometry(s[0], 2 * s[1], 4, 12); geo.rotateX(Math.PI / 2); }
    else if (g.type === "cylinder") { geo = new THREE.CylinderGeometry(s[0], s[0], 2 * s[1], 16); geo.rotateX(Math.PI / 2); }
    else if (g.type === "plane") {
      const side = 400;                       // MuJoCo's plane is infinite for contacts
      geo = new THREE.PlaneGeometry(side, side);
      const tex = checker(g.rgba);
      tex.repeat.set(side / 2, side / 2);     // 1 m squares
      const m = new THREE.Mesh(geo, new THREE.MeshLambertMaterial({ map: tex }));
      m.position.set(g.pos[0], g.pos[1], g.pos[2]);
      return m;
    }
    const mat = new THREE.MeshLambertMaterial({ color: tint || color(g.rgba) });
    const mesh = new THREE.Mesh(geo, mat);
    mesh.position.set(g.pos[0], g.pos[1], g.pos[2]);
    mesh.quaternion.set(g.quat[1], g.quat[2], g.quat[3], g.quat[0]);
    return mesh;
  }
  for (const g of meta.scene.static) scene.add(geomMesh(g));
  const bodies = meta.scene.bodies;
  // layer 0: the static scene; layer k + 1: trial k's robot (side by side, each view
  // shows its own robot only; overlaid, the one view shows all)
  trials.forEach((tr, t) => {
    tr.groups = bodies.map((b, k) => {
      const grp = new THREE.Group();
      grp.name = `${tr.label}/${b.name}`;
      b.geoms.forEach((g, n) => {
        const mesh = geomMesh(g, k === 0 && n === 0 ? new THREE.Color(tr.color) : null);
        mesh.layers.set(t + 1);
        grp.add(mesh);
      });
      scene.add(grp);
      return grp;
    });
  });

  // ---- cursor: seconds (align by time) or metres along the path (align by distance)
  const state = { cursor: 0, playing: false, speed: 1, align: "time", layout: "side", az: -2.3, el: 0.45, dist: 1.3 };
  R.state = state;
  const cursorMax = () => state.align === "time"
    ? Math.max(...trials.map((t) => t.duration))
    : Math.max(...trials.map((t) => t.reach[t.frames - 1]));
  function trialTime(tr, c = state.cursor) {
    if (state.align === "time") return Math.min(Math.max(c, tr.time[0]), tr.duration);
    const i = Math.min(lowerBound(tr.reach, c), tr.frames - 1);
    if (i === 0) return tr.time[0];
    const r0 = tr.reach[i - 1], r1 = tr.reach[i];
    const a = r1 > r0 ? Math.min(Math.max((c - r0) / (r1 - r0), 0), 1) : 1;
    return tr.time[i - 1] + a * (tr.time[i] - tr.time[i - 1]);
  }
  R.trialTime = (k) => trialTime(trials[k]);

  // ---- renderer and cameras
  const view = $("view");
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  view.appendChild(renderer.domElement);
  const cameras = trials.map(() => { const c = new THREE.PerspectiveCamera(45, 1, 0.02, 500); c.up.set(0, 0, 1); return c; });
  const labels = trials.map((tr) => {
    const d = document.createElement("div");
    d.className = "vlabel"; d.style.color = tr.color; d.textContent = tr.label;
    view.appendChild(d);
    return d;
  });
  let drag = null;
  renderer.domElement.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("pointerup", () => { drag = null; });
  window.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.az -= (e.clientX - drag[0]) * 0.01;
    state.el = Math.min(Math.max(state.el + (e.clientY - drag[1]) * 0.01, 0.05), 1.5);
    drag = [e.clientX, e.clientY];
    requestRender();
  });
  renderer.domElement.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.dist = Math.min(Math.max(state.dist * Math.exp(e.deltaY * 0.001), 0.3), 20);
    requestRender();
  }, { passive: false });

  function poseTrial(tr, t) {
    const p = poseAt(tr, t);
    const { xpos, xquat } = kinematics(bodies, p.pos, p.quat, p.q);
    tr.groups.forEach((g, k) => {
      g.position.set(xpos[k][0], xpos[k][1], xpos[k][2]);
      g.quaternion.set(xquat[k][1], xquat[k][2], xquat[k][3], xquat[k][0]);
    });
    tr.base = xpos[0];
  }
  function aim(cam, target) {
    const d = state.dist;
    cam.position.set(target[0] + d * Math.cos(state.el) * Math.cos(state.az),
                     target[1] + d * Math.cos(state.el) * Math.sin(state.az),
                     target[2] + d * Math.sin(state.el));
    cam.lookAt(target[0], target[1], target[2]);
  }
  function render() {
    for (const tr of trials) poseTrial(tr, trialTime(tr));
    const w = view.clientWidth, h = view.clientHeight;
    renderer.setSize(w, h, false);
    renderer.setScissorTest(true);
    const n = state.layout === "side" ? trials.length : 1;
    const vw = Math.floor(w / n);
    for (let k = 0; k < n; k++) {
      const cam = cameras[k];
      cam.layers.set(0);
      if (n === 1) trials.forEach((_, t) => cam.layers.enable(t + 1));
      else cam.layers.enable(k + 1);
      cam.aspect = vw / h; cam.updateProjectionMatrix();
      aim(cam, trials[k].base);
      renderer.setViewport(k * vw, 0, vw, h);
      renderer.setScissor(k * vw, 0, vw, h);
      renderer.render(scene, cam);
    }
    labels.forEach((d, k) => {
      d.style.display = k < n ? "" : "none";
      d.style.left = `${k * vw + 8}px`;
      if (state.layout === "overlay" && k === 0) d.textContent = trials.map((t) => t.label).join(" + ") + " (camera: " + trials[0].label + ")";
      else d.textContent = trials[k].label + (trials[k].body_pose === "fixed" ? " (log without body pose)" : "");
    });
    if (R.firstFrameMs === null) { R.firstFrameMs = performance.now(); $("status").textContent = ""; }
  }

  // ---- plots
  const moduleNames = meta.modules.length ? meta.modules : ["module"];
  const plotDefs = [
    { key: "frequency_hz", title: "CPG frequency (Hz)" },
    { key: "tracking_error", title: "tracking error (rad)" },
    { key: "heading_error", title: "heading error (rad)" },
    { key: "module_output", title: "module outputs (" + moduleNames.map((m, i) => `${m}: ${["solid", "dashed", "dotted"][i % 3]}`).join(", ") + ")" },
    { key: "motor_performance", title: "motor performance (slow zone < 1)" },
  ].filter((d) => trials.some((t) => t.ch[d.key]));
  const plotsEl = $("plots");
  const plots = plotDefs.map((d) => {
    const div = document.createElement("div");
    div.className = "plot";
    const cv = document.createElement("canvas");
    cv.dataset.key = d.key;
    div.appendChild(cv);
    plotsEl.appendChild(div);
    cv.addEventListener("click", (e) => {
      const rect = cv.getBoundingClientRect();
      const p = plotsGeom;
      const x = (e.clientX - rect.left) * (cv.width / rect.width);
      const frac = (x - p.left) / (cv.width - p.left - p.right);
      seek(Math.min(Math.max(frac, 0), 1) * cursorMax());
    });
    return { ...d, cv, bg: null };
  });
  const plotsGeom = { left: 46, right: 8, top: 16, bottom: 16 };
  R.plotGeometry = () => ({ ...plotsGeom, cssWidth: plots.length ? plots[0].cv.getBoundingClientRect().width : 0, canvasWidth: plots.length ? plots[0].cv.width : 0 });
  const xOf = (tr, i) => (state.align === "time" ? tr.time[i] : tr.prog[i]);
  const sectionBands = () => {
    const out = [];
    if (state.align === "distance") {
      for (const s of meta.sections) out.push([s.start_m, s.end_m, s.name]);
      return out;
    }
    const tr = trials[0];
    if (!tr.ch.section) return out;
    const sec = tr.ch.section[0];
    let start = 0;
    for (let i = 1; i <= tr.frames; i++) {
      if (i === tr.frames || sec[i] !== sec[start]) {
        const s = meta.sections[sec[start]];
        if (s) out.push([tr.time[start], tr.time[Math.min(i, tr.frames - 1)], s.name]);
        start = i;
      }
    }
    return out;
  };
  function drawBackground(p) {
    const cv = p.cv, dpr = window.devicePixelRatio || 1;
    cv.width = Math.max(1, Math.round(cv.clientWidth * dpr));
    cv.height = Math.max(1, Math.round(cv.clientHeight * dpr));
    const bg = document.createElement("canvas");
    bg.width = cv.width; bg.height = cv.height;
    const g = bg.getContext("2d");
    const G = plotsGeom, W = cv.width - G.left - G.right, H = cv.height - G.top - G.bottom;
    const xmax = cursorMax() || 1;
    let lo = Infinity, hi = -Infinity;
    for (const tr of trials) for (const col of tr.ch[p.key] || []) for (const v of col) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!(hi > lo)) { const v = isFinite(lo) ? lo : 0; lo = v - 0.1 * (Math.abs(v) || 1); hi = v + 0.1 * (Math.abs(v) || 1); }
    const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    const X = (x) => G.left + (x / xmax) * W, Y = (y) => G.top + (1 - (y - lo) / (hi - lo)) * H;
    g.fillStyle = "#fff"; g.fillRect(0, 0, bg.width, bg.height);
    sectionBands().forEach(([a, b, name], k) => {
      g.fillStyle = k % 2 ? "rgba(120,140,170,0.10)" : "rgba(200,170,110,0.12)";
      g.fillRect(X(a), G.top, Math.max(X(b) - X(a), 1), H);
      if (p === plots[0] && X(b) - X(a) > 60 * dpr) { g.fillStyle = "#777"; g.font = `${10 * dpr}px sans-serif`; g.fillText(name, X(a) + 2, G.top + H - 3); }
    });
    g.strokeStyle = "#999"; g.lineWidth = 1; g.strokeRect(G.left, G.top, W, H);
    g.fillStyle = "#333"; g.font = `${11 * dpr}px sans-serif`;
    g.fillText(p.title, G.left, G.top - 4);
    g.font = `${10 * dpr}px sans-serif`;
    g.fillText(hi.toPrecision(3), 2, G.top + 8); g.fillText(lo.toPrecision(3), 2, G.top + H);
    g.fillText(`${xmax.toFixed(0)} ${state.align === "time" ? "s" : "m"}`, G.left + W - 40 * dpr, G.top + H + 13 * dpr);
    for (const tr of trials) {
      const cols = tr.ch[p.key];
      if (!cols) continue;
      cols.forEach((col, m) => {
        g.strokeStyle = tr.color; g.lineWidth = dpr;
        g.setLineDash(m === 0 ? [] : m === 1 ? [6 * dpr, 3 * dpr] : [2 * dpr, 2 * dpr]);
        g.beginPath();
        let pen = false;
        const step = Math.max(1, Math.floor(tr.frames / (W * 2)));
        for (let i = 0; i < tr.frames; i += step) {
          let v = col[i];
          for (let k = 1; k < step && i + k < tr.frames; k++) { const u = col[i + k]; if (Math.abs(u) > Math.abs(v)) v = u; }
          if (!isFinite(v)) { pen = false; continue; }
          const px = X(xOf(tr, i)), py = Y(v);
          if (!pen) { g.moveTo(px, py); pen = true; } else g.lineTo(px, py);
        }
        g.stroke();
      });
    }
    g.setLineDash([]);
    p.bg = bg;
  }
  function drawCursors() {
    const xmax = cursorMax() || 1;
    R.plotCursorX = [];
    for (const p of plots) {
      const g = p.cv.getContext("2d");
      if (!p.bg) continue;
      g.drawImage(p.bg, 0, 0);
      const G = plotsGeom, W = p.cv.width - G.left - G.right;
      const x = G.left + (state.cursor / xmax) * W;
      g.strokeStyle = "#000"; g.lineWidth = 1.5;
      g.beginPath(); g.moveTo(x, G.top); g.lineTo(x, p.cv.height - G.bottom); g.stroke();
      R.plotCursorX.push(x);
    }
  }
  function redrawPlots() { plots.forEach(drawBackground); drawCursors(); }

  // ---- controls
  const scrub = $("scrub");
  function syncScrub() {
    scrub.max = String(cursorMax());
    scrub.step = "any";               // the bar shows the cursor exactly, not rounded
  }
  function label() {
    const unit = state.align === "time" ? "s" : "m";
    $("clock").textContent = `${state.cursor.toFixed(state.align === "time" ? 2 : 3)} ${unit}` +
      (state.align === "distance" ? ` (${trials.map((t) => trialTime(t).toFixed(1) + " s").join(", ")})` : "");
  }
  let pending = false;
  function requestRender() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; render(); drawCursors(); });
  }
  function seek(c) {
    state.cursor = Math.min(Math.max(Number(c), 0), cursorMax());
    scrub.value = String(state.cursor);
    label();
    render();                 // synchronous: the page's pose is the cursor's right away
    drawCursors();
  }
  R.seek = seek;
  R.cursor = () => state.cursor;
  R.cursorMax = cursorMax;
  R.setAlign = (a) => { $("align").value = a; $("align").dispatchEvent(new Event("change")); };
  R.setLayout = (a) => { $("layout").value = a; $("layout").dispatchEvent(new Event("change")); };
  R.bodyPositions = (k) => {
    const tr = trials[k], out = {};
    tr.groups.forEach((g, n) => { g.updateMatrixWorld(true); const v = new THREE.Vector3().setFromMatrixPosition(g.matrixWorld); out[bodies[n].name] = [v.x, v.y, v.z]; });
    return out;
  };
  scrub.addEventListener("input", () => seek(scrub.value));
  $("speed").addEventListener("change", (e) => { state.speed = Number(e.target.value); });
  $("align").addEventListener("change", (e) => {
    const t = trialTime(trials[0]);
    state.align = e.target.value;
    syncScrub(); redrawPlots();
    seek(state.align === "time" ? t : trials[0].reach[frameAt(trials[0], t)[0]]);
  });
  $("layout").addEventListener("change", (e) => { state.layout = e.target.value; requestRender(); });
  const playBtn = $("play");
  function setPlaying(on) { state.playing = on; playBtn.innerHTML = on ? "&#10074;&#10074; pause" : "&#9654; play"; if (on) tick.last = performance.now(); }
  playBtn.addEventListener("click", () => setPlaying(!state.playing));
  window.addEventListener("keydown", (e) => { if (e.code === "Space" && e.target === document.body) { e.preventDefault(); setPlaying(!state.playing); } });
  function tick(now) {
    if (state.playing) {
      const dt = Math.min((now - (tick.last || now)) / 1000, 0.1) * state.speed;
      if (state.align === "time") seek(state.cursor + dt);
      else { const tr = trials[0], t = Math.min(trialTime(tr) + dt, tr.duration); seek(tr.reach[frameAt(tr, t)[0]] + 1e-9); }
      if (state.cursor >= cursorMax()) setPlaying(false);
    }
    tick.last = now;
    requestAnimationFrame(tick);
  }
  window.addEventListener("resize", () => { redrawPlots(); requestRender(); });

  $("legend").innerHTML = trials.map((t) => `<span class="sw" style="background:${t.color}"></span>${t.label}: ${t.status}` +
    (t.finished_at_s != null ? ` at ${t.finished_at_s.toFixed(1)} s` : ` (${t.duration.toFixed(1)} s${t.reason ? ", " + t.reason : ""})`) +
    (t.source === "run log" ? ` [run log${t.body_pose === "fixed" ? ", no body pose" : ""}]` : "")).join("");
  syncScrub();
  redrawPlots();
  const start = Number(hash.get("t"));
  seek(Number.isFinite(start) ? start : 0);
  requestAnimationFrame(tick);
  R.ready = true;
}

main().catch((err) => {
  R.errors.push(String(err && err.stack || err));
  $("status").textContent = "replay failed: " + err;
  console.error(err);
});
