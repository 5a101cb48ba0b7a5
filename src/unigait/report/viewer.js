/* unigait 3D viewer: a small, self-contained canvas-2D renderer of the robot's URDF primitives
 * (boxes, cylinders, spheres) with flat shading and painter's-algorithm depth ordering.
 * Part of unigait (MIT licence).  No WebGL and no external library, so the page works offline,
 * from a file, and in a browser without a GPU.
 *
 * Input: <script type="application/json" id="unigait-scene"> {"scenes": [...], "offsets": [...]}
 * where each scene is unigait.report.scene.build_scene's output (body poses per frame, computed
 * in Python by forward kinematics from trajectory.csv) and offsets[k] = [dx, dy] [m] places scene
 * k beside the others.  Controls: #play, #time (slider, s), #speed, #reset-view; drag to orbit,
 * wheel to zoom, space to play/pause.
 */
(function () {
  "use strict";
  var el = document.getElementById("unigait-scene");
  var canvas = document.getElementById("view3d");
  if (!el || !canvas) { return; }
  var data = JSON.parse(el.textContent);
  var scenes = data.scenes, offsets = data.offsets;
  var ctx = canvas.getContext("2d");
  var playBtn = document.getElementById("play");
  var slider = document.getElementById("time");
  var label = document.getElementById("time-label");
  var speedSel = document.getElementById("speed");
  var resetBtn = document.getElementById("reset-view");
  var SIDE = { left: "rgba(31,119,180,", right: "rgba(214,39,40," };

  // ---------------------------------------------------------------- geometry (link frame)
  function boxMesh(sx, sy, sz) {
    var v = [], f = [];
    for (var i = 0; i < 8; i++) {
      v.push([(i & 1 ? 0.5 : -0.5) * sx, (i & 2 ? 0.5 : -0.5) * sy, (i & 4 ? 0.5 : -0.5) * sz]);
    }
    f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    return { v: v, f: f };
  }
  function cylinderMesh(r, len, n) {
    var v = [], f = [], top = [], bot = [];
    for (var i = 0; i < n; i++) {
      var a = 2 * Math.PI * i / n;
      v.push([r * Math.cos(a), r * Math.sin(a), -len / 2]);
      v.push([r * Math.cos(a), r * Math.sin(a), len / 2]);
    }
    for (i = 0; i < n; i++) {
      var j = (i + 1) % n;
      f.push([2 * i, 2 * j, 2 * j + 1, 2 * i + 1]);
      bot.push(2 * (n - 1 - i));
      top.push(2 * i + 1);
    }
    f.push(bot, top);
    return { v: v, f: f };
  }
  function sphereMesh(r, nu, nv) {
    var v = [], f = [];
    for (var k = 0; k <= nv; k++) {
      var th = Math.PI * k / nv;
      for (var i = 0; i < nu; i++) {
        var ph = 2 * Math.PI * i / nu;
        v.push([r * Math.sin(th) * Math.cos(ph), r * Math.sin(th) * Math.sin(ph), r * Math.cos(th)]);
      }
    }
    for (k = 0; k < nv; k++) {
      for (i = 0; i < nu; i++) {
        var j = (i + 1) % nu;
        f.push([k * nu + i, (k + 1) * nu + i, (k + 1) * nu + j, k * nu + j]);
      }
    }
    return { v: v, f: f };
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { var l = Math.sqrt(dot(a, a)) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
  function rot(R, x) { // R row-major 9
    return [R[0] * x[0] + R[1] * x[1] + R[2] * x[2], R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
            R[6] * x[0] + R[7] * x[1] + R[8] * x[2]];
  }

  // every shape's vertices and face normals in its link frame, once
  scenes.forEach(function (sc) {
    sc.meshes = sc.shapes.map(function (s) {
      var m = s.kind === "box" ? boxMesh(s.size[0], s.size[1], s.size[2])
        : s.kind === "cylinder" ? cylinderMesh(s.size[0], s.size[1], 16) : sphereMesh(s.size[0], 10, 6);
      var R = [].concat(s.R[0], s.R[1], s.R[2]);
      var v = m.v.map(function (x) { var y = rot(R, x); return [y[0] + s.p[0], y[1] + s.p[1], y[2] + s.p[2]]; });
      var n = m.f.map(function (face) {
        return norm(cross(sub(v[face[1]], v[face[0]]), sub(v[face[2]], v[face[0]])));
      });
      n = n.map(function (nn, i) {
        var c = [0, 0, 0];
        m.f[i].forEach(function (k) { c[0] += v[k][0]; c[1] += v[k][1]; c[2] += v[k][2]; });
        c = [c[0] / m.f[i].length - s.p[0], c[1] / m.f[i].length - s.p[1], c[2] / m.f[i].length - s.p[2]];
        return dot(nn, c) < 0 ? [-nn[0], -nn[1], -nn[2]] : nn; // outwards, whatever the winding
      });
      return { v: v, f: m.f, n: n, body: s.body, rgb: s.rgb };
    });
    sc.t0 = sc.t[0];
    sc.T = sc.t[sc.t.length - 1] - sc.t0;
  });
  var T = Math.max.apply(null, scenes.map(function (s) { return s.T; }));

  // world bounds of all scenes, for the camera target and the ground grid
  var ext = [Infinity, -Infinity, Infinity, -Infinity, 0];
  scenes.forEach(function (sc, k) {
    var o = offsets[k];
    ext[0] = Math.min(ext[0], sc.extent[0] + o[0]); ext[1] = Math.max(ext[1], sc.extent[1] + o[0]);
    ext[2] = Math.min(ext[2], sc.extent[2] + o[1]); ext[3] = Math.max(ext[3], sc.extent[3] + o[1]);
    ext[4] = Math.max(ext[4], sc.extent[4]);
  });
  var size = Math.max(ext[1] - ext[0], ext[3] - ext[2], ext[4]);
  var home = { az: -40, el: 15, dist: 2.2 * size + 0.25,
               target: [(ext[0] + ext[1]) / 2, (ext[2] + ext[3]) / 2, 0.45 * ext[4]] };
  var cam = { az: home.az, el: home.el, dist: home.dist, target: home.target.slice() };
  var state = { t: 0, playing: false, speed: 1, dirty: true, frames: 0 };

  // ---------------------------------------------------------------- camera
  var eye, fw, rt, up, focal, W, H;
  function setupCamera() {
    var dpr = window.devicePixelRatio || 1;
    var cw = canvas.clientWidth || 800, ch = canvas.clientHeight || 500;
    if (canvas.width !== Math.round(cw * dpr) || canvas.height !== Math.round(ch * dpr)) {
      canvas.width = Math.round(cw * dpr); canvas.height = Math.round(ch * dpr);
    }
    W = canvas.width; H = canvas.height;
    var a = cam.az * Math.PI / 180, e = cam.el * Math.PI / 180;
    eye = [cam.target[0] + cam.dist * Math.cos(e) * Math.cos(a), cam.target[1] + cam.dist * Math.cos(e) * Math.sin(a),
           cam.target[2] + cam.dist * Math.sin(e)];
    fw = norm(sub(cam.target, eye));
    rt = norm(cross(fw, [0, 0, 1]));
    up = cross(rt, fw);
    focal = H / (2 * Math.tan(35 * Math.PI / 360));
  }
  function project(P) { // -> [sx, sy, depth]; depth <= near: behind the camera
    var d = sub(P, eye), z = dot(d, fw);
    return [W / 2 + focal * dot(d, rt) / z, H / 2 - focal * dot(d, up) / z, z];
  }
  var NEAR = 0.05;

  // ---------------------------------------------------------------- drawing
  function frameOf(sc, t) { // last frame at or before t (relative to the scene's start)
    var lo = 0, hi = sc.t.length - 1, tt = sc.t0 + Math.min(t, sc.T);
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (sc.t[mid] <= tt + 1e-9) { lo = mid; } else { hi = mid - 1; } }
    return lo;
  }
  function polyline(pts, o, style, width, dash) {
    ctx.beginPath();
    var started = false;
    for (var i = 0; i < pts.length; i++) {
      var q = project([pts[i][0] + o[0], pts[i][1] + o[1], 0.0005]);
      if (q[2] < NEAR) { started = false; continue; }
      if (started) { ctx.lineTo(q[0], q[1]); } else { ctx.moveTo(q[0], q[1]); started = true; }
    }
    ctx.strokeStyle = style; ctx.lineWidth = width; ctx.setLineDash(dash || []); ctx.stroke(); ctx.setLineDash([]);
  }
  function drawGround() {
    var m = 0.15, step = 0.05;
    var x0 = Math.floor((ext[0] - m) / step) * step, x1 = Math.ceil((ext[1] + m) / step) * step;
    var y0 = Math.floor((ext[2] - m) / step) * step, y1 = Math.ceil((ext[3] + m) / step) * step;
    var c = [[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]].map(project);
    if (c.every(function (q) { return q[2] > NEAR; })) {
      ctx.beginPath(); ctx.moveTo(c[0][0], c[0][1]);
      for (var i = 1; i < 4; i++) { ctx.lineTo(c[i][0], c[i][1]); }
      ctx.closePath(); ctx.fillStyle = "#eef0ea"; ctx.fill();
    }
    ctx.lineWidth = 1; ctx.strokeStyle = "rgba(0,0,0,0.12)";
    ctx.beginPath();
    for (var x = x0; x <= x1 + 1e-9; x += step) { seg([x, y0, 0], [x, y1, 0]); }
    for (var y = y0; y <= y1 + 1e-9; y += step) { seg([x0, y, 0], [x1, y, 0]); }
    ctx.stroke();
    function seg(a, b) {
      var p = project(a), q = project(b);
      if (p[2] > NEAR && q[2] > NEAR) { ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); }
    }
  }
  function drawScene(sc, o, f, faces) {
    sc.footholds.forEach(function (fh) {
      var q = fh.corners.map(function (c) { return project([c[0] + o[0], c[1] + o[1], 0.0003]); });
      if (q.some(function (p) { return p[2] < NEAR; })) { return; }
      ctx.beginPath(); ctx.moveTo(q[0][0], q[0][1]);
      for (var i = 1; i < q.length; i++) { ctx.lineTo(q[i][0], q[i][1]); }
      ctx.closePath(); ctx.fillStyle = SIDE[fh.side] + "0.18)"; ctx.fill();
      ctx.strokeStyle = SIDE[fh.side] + "0.9)"; ctx.lineWidth = 1.5; ctx.stroke();
    });
    polyline(sc.com, o, "rgba(255,127,14,0.9)", 2, [6, 4]);
    polyline(sc.zmp, o, "rgba(148,103,189,0.9)", 2);
    [[sc.zmp[f], "rgb(148,103,189)"], [sc.com[f], "rgb(255,127,14)"]].forEach(function (m) {
      var q = project([m[0][0] + o[0], m[0][1] + o[1], 0.001]);
      if (q[2] < NEAR) { return; }
      ctx.beginPath(); ctx.arc(q[0], q[1], 4 * (W / 900), 0, 2 * Math.PI); ctx.fillStyle = m[1]; ctx.fill();
    });
    var pose = sc.poses[f];
    var L = norm([0.35, -0.5, 0.8]);
    sc.meshes.forEach(function (m) {
      var P = pose[m.body], R = P.slice(3), p = [P[0] + o[0], P[1] + o[1], P[2]];
      var wv = m.v.map(function (x) { var y = rot(R, x); return [y[0] + p[0], y[1] + p[1], y[2] + p[2]]; });
      var pv = wv.map(project);
      for (var i = 0; i < m.f.length; i++) {
        var face = m.f[i], n = rot(R, m.n[i]);
        var c = [0, 0, 0], zmin = Infinity, zsum = 0;
        for (var k = 0; k < face.length; k++) {
          var w = wv[face[k]]; c[0] += w[0]; c[1] += w[1]; c[2] += w[2];
          zmin = Math.min(zmin, pv[face[k]][2]); zsum += pv[face[k]][2];
        }
        c = [c[0] / face.length, c[1] / face.length, c[2] / face.length];
        var toEye = norm(sub(eye, c));
        if (dot(n, toEye) <= 0 || zmin < NEAR) { continue; }
        var s = 0.32 + 0.45 * Math.max(0, dot(n, L)) + 0.28 * dot(n, toEye);
        faces.push({ z: zsum / face.length, pts: face.map(function (k) { return pv[k]; }),
                     rgb: m.rgb.map(function (x) { return Math.min(255, Math.round(255 * x * s)); }) });
      }
    });
  }
  function render() {
    setupCamera();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    var g = ctx.createLinearGradient(0, 0, 0, H);
    g.addColorStop(0, "#dfe7f1"); g.addColorStop(1, "#f7f9fb");
    ctx.fillStyle = g; ctx.fillRect(0, 0, W, H);
    drawGround();
    var faces = [], frames = [];
    scenes.forEach(function (sc, k) { var f = frameOf(sc, state.t); frames.push(f); drawScene(sc, offsets[k], f, faces); });
    faces.sort(function (a, b) { return b.z - a.z; });
    ctx.lineJoin = "round";
    faces.forEach(function (fc) {
      ctx.beginPath(); ctx.moveTo(fc.pts[0][0], fc.pts[0][1]);
      for (var i = 1; i < fc.pts.length; i++) { ctx.lineTo(fc.pts[i][0], fc.pts[i][1]); }
      ctx.closePath();
      var col = "rgb(" + fc.rgb.join(",") + ")";
      ctx.fillStyle = col; ctx.fill(); ctx.strokeStyle = col; ctx.lineWidth = 0.6; ctx.stroke();
    });
    // labels: each scene's name and phase above its robot
    var fs = Math.round(13 * Math.max(1, W / 1100));
    ctx.font = fs + "px sans-serif"; ctx.textAlign = "center"; ctx.fillStyle = "#222";
    scenes.forEach(function (sc, k) {
      var f = frames[k], P = sc.poses[f][0], o = offsets[k];
      var q = project([P[0] + o[0], P[1] + o[1], sc.extent[4] + 0.04]);
      if (q[2] > NEAR) { ctx.fillText(sc.name + ": " + sc.phase[f], q[0], q[1]); }
    });
    ctx.textAlign = "left";
    ctx.fillText("t = " + state.t.toFixed(3) + " s", 10, fs + 6);
    state.frames += 1;
  }

  // ---------------------------------------------------------------- controls
  function setTime(t) {
    state.t = Math.max(0, Math.min(T, t)); slider.value = state.t.toFixed(3);
    label.textContent = state.t.toFixed(3) + " / " + T.toFixed(3) + " s"; state.dirty = true;
  }
  function setPlaying(p) {
    state.playing = p; playBtn.textContent = p ? "Pause" : "Play";
    playBtn.setAttribute("aria-pressed", p ? "true" : "false"); last = null;
  }
  slider.min = "0"; slider.max = T.toFixed(3); slider.step = "0.001";
  slider.addEventListener("input", function () { setPlaying(false); setTime(parseFloat(slider.value)); });
  playBtn.addEventListener("click", function () {
    if (!state.playing && state.t >= T - 1e-9) { setTime(0); }
    setPlaying(!state.playing);
  });
  if (speedSel) { speedSel.addEventListener("change", function () { state.speed = parseFloat(speedSel.value) || 1; }); }
  if (resetBtn) {
    resetBtn.addEventListener("click", function () {
      cam.az = home.az; cam.el = home.el; cam.dist = home.dist; cam.target = home.target.slice(); state.dirty = true;
    });
  }
  var drag = null;
  canvas.addEventListener("pointerdown", function (e) {
    drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) { return; }
    cam.az -= 0.4 * (e.clientX - drag[0]);
    cam.el = Math.max(-5, Math.min(89, cam.el + 0.4 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY]; state.dirty = true;
  });
  canvas.addEventListener("pointerup", function () { drag = null; });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    cam.dist = Math.max(0.3, Math.min(20, cam.dist * Math.exp(0.001 * e.deltaY))); state.dirty = true;
  }, { passive: false });
  document.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target === document.body) { e.preventDefault(); playBtn.click(); }
  });
  window.addEventListener("resize", function () { state.dirty = true; });

  var last = null;
  function tick(now) {
    if (state.playing) {
      if (last !== null) {
        var t = state.t + state.speed * (now - last) / 1000;
        setTime(t > T ? t - T : t);
      }
      last = now;
    }
    if (state.dirty) { state.dirty = false; render(); }
    window.requestAnimationFrame(tick);
  }
  setTime(0);
  setPlaying(false);
  /* read-only view of the state, for the report's browser test and for debugging from the console */
  window.unigaitViewer = {
    get time() { return state.t; }, get playing() { return state.playing; }, get duration() { return T; },
    get renders() { return state.frames; }, frameIndex: function (k) { return frameOf(scenes[k || 0], state.t); }
  };
  window.requestAnimationFrame(tick);
})();
