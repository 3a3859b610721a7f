// exosmc's run viewer: the scene of exosmc.viewer.scene drawn with the meshcat viewer (three.js),
// played back with its time, joint errors, cuff forces and events. Reads the JSON in
// #exosmc-data; exposes window.exosmc (seek, play, pause, state) for scripts and tests.
(function () {
  "use strict";
  const DATA = JSON.parse(document.getElementById("exosmc-data").textContent);
  const THREE = MeshCat.THREE;
  const F = DATA.times.length;
  const fps = DATA.fps;
  const duration = DATA.times[F - 1];
  const B = DATA.bodies.length;
  const n = DATA.joint_names.length;

  function floats(b64) { // little-endian float32, base64
    const bytes = atob(b64);
    const buffer = new ArrayBuffer(bytes.length);
    const view = new Uint8Array(buffer);
    for (let i = 0; i < bytes.length; i++) view[i] = bytes.charCodeAt(i);
    return new Float32Array(buffer);
  }

  const pane = document.getElementById("scene");
  const viewer = new MeshCat.Viewer(pane);
  // meshcat sizes its canvas to the window's height; ours is the pane's, below the panel
  function fit() { viewer.set_3d_pane_size(pane.clientWidth, pane.clientHeight); }
  window.addEventListener("resize", fit);
  viewer.set_property(["Background"], "top_color", [0.96, 0.97, 0.99]);
  viewer.set_property(["Background"], "bottom_color", [0.80, 0.84, 0.90]);

  // -- solids -------------------------------------------------------------------------------------
  const ROLE_COLOR = {wearer: 0xe2b08c, cuff: 0x4d4d4d};
  const CUFF_IDLE = new THREE.Color(0x4d4d4d), CUFF_LOADED = new THREE.Color(0xd62728);
  function material(role, color) {
    const c = role in ROLE_COLOR ? ROLE_COLOR[role] : new THREE.Color(color);
    const m = new THREE.MeshLambertMaterial({color: c});
    if (role === "wearer") { m.transparent = true; m.opacity = 0.35; m.depthWrite = false; }
    if (role === "cuff") { m.transparent = true; m.opacity = 0.6; }
    return m;
  }
  function geometry(shape) {
    const s = shape.size;
    if (shape.kind === "box") return new THREE.BoxGeometry(s[0], s[1], s[2]);
    if (shape.kind === "sphere") return new THREE.SphereGeometry(s[0], 20, 14);
    if (shape.kind === "cylinder") return new THREE.CylinderGeometry(s[0], s[0], s[1], 28);
    if (shape.kind === "capsule") return {capsule: true, radius: s[0], length: s[1]}; // see solid()
    throw new Error("unknown shape kind " + shape.kind);
  }
  function matrix(p) { // 12 numbers, rows of [R | t]
    const m = new THREE.Matrix4();
    m.set(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], 0, 0, 0, 1);
    return m;
  }
  // three's cylinders run along y; our shapes' along z
  const Y_TO_Z = new THREE.Matrix4().makeRotationX(Math.PI / 2);
  function solid(shape, color, cuffs) {
    const mat = material(shape.role, color);
    if (shape.role === "cuff" && shape.name) (cuffs[shape.name] = cuffs[shape.name] || []).push(mat);
    const g = geometry(shape);
    const holder = new THREE.Group();
    holder.matrixAutoUpdate = false;
    holder.matrix.copy(matrix(shape.pose));
    if (g.capsule) { // three r132 has no capsule: an open cylinder and two spheres
      const body = new THREE.Mesh(new THREE.CylinderGeometry(g.radius, g.radius, g.length, 28, 1, true), mat);
      body.applyMatrix4(Y_TO_Z);
      holder.add(body);
      for (const end of [-0.5, 0.5]) {
        const cap = new THREE.Mesh(new THREE.SphereGeometry(g.radius, 20, 14), mat);
        cap.position.set(0, 0, end * g.length);
        holder.add(cap);
      }
    } else {
      const mesh = new THREE.Mesh(g, mat);
      if (shape.kind === "cylinder") mesh.applyMatrix4(Y_TO_Z);
      holder.add(mesh);
    }
    return holder;
  }
  function line(points, color, width) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(points, 3));
    return new THREE.Line(geometry, new THREE.LineBasicMaterial({color: color, linewidth: width || 1}));
  }
  function marker(position, color) {
    const mesh = new THREE.Mesh(new THREE.SphereGeometry(0.012, 16, 10), new THREE.MeshBasicMaterial({color: color}));
    mesh.position.set(position[0], position[1], position[2]);
    return mesh;
  }

  // -- the tracks ---------------------------------------------------------------------------------
  const desired = floats(DATA.desired);
  const tracks = DATA.tracks.map(function (track, index) {
    const root = ["exosmc", track.label];
    const poses = floats(track.poses); // F x B x 12
    const trace = floats(track.trace); // F x 3
    const errors = floats(track.errors); // F x n
    const cuffs = {};
    for (const name in track.cuff_force) cuffs[name] = floats(track.cuff_force[name]);
    const cuffMaterials = {}; // by cuff: the materials its force colours
    const nodes = DATA.bodies.map(function (body) {
      const group = new THREE.Group();
      for (const shape of body.shapes) group.add(solid(shape, track.color, cuffMaterials));
      viewer.set_object(root.concat(["arm", body.name]), group);
      return viewer.scene_tree.find(root.concat(["arm", body.name])).object;
    });
    const path = line(trace, track.color, 2);
    viewer.set_object(root.concat(["trace"]), path);
    viewer.set_object(root.concat(["desired"]), line(desired, 0x222222, 1));
    // the events, each a marker where the hand was when it happened, shown once it has
    const events = track.events.map(function (event, e) {
      const f = Math.min(F - 1, Math.max(0, Math.round(event.t * fps)));
      const hand = [trace[3 * f], trace[3 * f + 1], trace[3 * f + 2]];
      const stop = !String(event.kind).startsWith("fault");
      const mark = marker(hand, stop ? 0xd62728 : 0xff9900);
      viewer.set_object(root.concat(["events", "event" + e]), mark);
      return {event: event, frame: f, node: viewer.scene_tree.find(root.concat(["events", "event" + e])).object};
    });
    return {track: track, index: index, root: root, poses: poses, trace: trace, errors: errors, cuffs: cuffs,
            nodes: nodes, path: path, events: events, cuffMaterials: cuffMaterials};
  });

  // -- framing: the camera on the desired path, a floor below everything (exosmc.viewer.scene) -----
  const view = DATA.view;
  const centre = new THREE.Vector3(view.centre[0], view.centre[1], view.centre[2]);
  const grid = new THREE.GridHelper(2, 20, 0x888888, 0xbbbbbb);
  grid.rotateX(Math.PI / 2);
  viewer.set_object(["Grid"], grid);
  viewer.set_transform(["Grid"], new THREE.Matrix4().makeTranslation(centre.x, centre.y, view.floor).toArray());
  viewer.set_property(["Axes"], "visible", false);
  function frameCamera() {
    // where exosmc.viewer.scene.camera starts it; the camera's node is turned (y up inside it):
    // world (x, y, z) is (x, z, -y) there
    const eye = view[layout].eye, target = view[layout].target;
    viewer.camera.fov = view.fov;
    viewer.camera.position.set(eye[0], eye[2], -eye[1]);
    viewer.controls.target.set(target[0], target[2], -target[1]);
    viewer.controls.update();
    viewer.set_dirty();
  }

  // -- playback -----------------------------------------------------------------------------------
  let time = 0, playing = false, speed = 1, layout = "overlay", last = null;
  const slider = document.getElementById("time");
  slider.max = String(duration);
  slider.step = String(1 / fps);
  const clock = document.getElementById("clock");
  const play = document.getElementById("play");
  const m = new THREE.Matrix4();

  function frameAt(t) { return Math.min(F - 1, Math.max(0, Math.floor(t * fps + 1e-6))); }

  function draw() {
    const f = frameAt(time);
    for (const t of tracks) {
      const shift = view[layout].shifts[t.index];
      for (let b = 0; b < B; b++) {
        const p = t.poses.subarray((f * B + b) * 12, (f * B + b + 1) * 12);
        m.set(p[0], p[1], p[2], p[3] + shift[0], p[4], p[5], p[6], p[7] + shift[1], p[8], p[9], p[10], p[11] + shift[2],
              0, 0, 0, 1);
        m.decompose(t.nodes[b].position, t.nodes[b].quaternion, t.nodes[b].scale);
      }
      t.path.geometry.setDrawRange(0, f + 1);
      for (const name of ["trace", "desired", "events"]) {
        viewer.scene_tree.find(t.root.concat([name])).object.position.set(shift[0], shift[1], shift[2]);
      }
      for (const e of t.events) e.node.visible = f >= e.frame;
      for (const name in t.cuffMaterials) { // grey at no force, red at the largest of these runs
        const v = t.cuffs[name] ? t.cuffs[name][f] : NaN;
        const share = isFinite(v) && DATA.cuff_scale > 0 ? Math.min(1, v / DATA.cuff_scale) : 0;
        for (const mat of t.cuffMaterials[name]) mat.color.copy(CUFF_IDLE).lerp(CUFF_LOADED, share);
      }
    }
    viewer.set_dirty();
    slider.value = String(time);
    clock.textContent = "t = " + time.toFixed(2) + " s / " + duration.toFixed(2) + " s";
    play.textContent = playing ? "pause" : "play";
    table(f);
  }

  // -- the panel ----------------------------------------------------------------------------------
  const deg = 180 / Math.PI;
  function cell(text, cls) { const td = document.createElement("td"); td.textContent = text; if (cls) td.className = cls; return td; }
  const rows = document.getElementById("rows");
  const head = document.getElementById("head");
  const cuffNames = tracks.length ? Object.keys(tracks[0].cuffs) : [];
  (function header() {
    const tr = document.createElement("tr");
    for (const h of ["", "controller", "state", "|e| max"]) tr.appendChild(cell(h));
    for (let j = 0; j < n; j++) { const td = cell("e" + (j + 1)); td.title = DATA.joint_names[j]; tr.appendChild(td); }
    for (const c of cuffNames) tr.appendChild(cell("cuff " + c.replace("_", " ") + " N"));
    head.appendChild(tr);
  })();
  const rowCells = tracks.map(function (t) {
    const tr = document.createElement("tr");
    const swatch = cell("\u25a0");
    swatch.style.color = t.track.color;
    tr.appendChild(swatch);
    tr.appendChild(cell(t.track.label));
    const cells = [];
    for (let i = 0; i < 2 + n + cuffNames.length; i++) { const td = cell(""); cells.push(td); tr.appendChild(td); }
    rows.appendChild(tr);
    return cells;
  });
  if (cuffNames.length) document.getElementById("cuff-scale").textContent =
    "cuffs: grey at 0 N, red at " + DATA.cuff_scale.toFixed(1) + " N (the largest force of any cuff in these runs)";
  const eventList = document.getElementById("events");
  const eventItems = [];
  tracks.forEach(function (t) {
    for (const e of t.events) {
      const li = document.createElement("li");
      const ev = e.event;
      li.textContent = ev.t.toFixed(3) + " s  " + t.track.label + "  joint " + ev.joint + "  " + ev.kind +
        (ev.detail === null ? "" : "  " + Number(ev.detail).toPrecision(3));
      eventList.appendChild(li);
      eventItems.push({li: li, frame: e.frame});
    }
  });
  if (!eventItems.length) { const li = document.createElement("li"); li.textContent = "none"; eventList.appendChild(li); }

  function table(f) {
    tracks.forEach(function (t, i) {
      const cells = rowCells[i];
      const live = t.track.live[f];
      const stopped = !live && t.track.status !== "ok";
      cells[0].textContent = stopped ? t.track.status + " at " + Number(t.track.stop_time).toFixed(2) + " s" :
        (f === F - 1 ? "done" : "running");
      cells[0].className = stopped ? "bad" : "";
      cells[0].title = stopped ? t.track.message : "";
      let worst = 0;
      for (let j = 0; j < n; j++) {
        const e = t.errors[f * n + j] * deg;
        worst = Math.max(worst, Math.abs(e));
        cells[2 + j].textContent = e.toFixed(2);
      }
      cells[1].textContent = worst.toFixed(2) + "\u00b0";
      cuffNames.forEach(function (c, k) { const v = t.cuffs[c][f]; cells[2 + n + k].textContent = isFinite(v) ? v.toFixed(1) : "-"; });
    });
    for (const item of eventItems) item.li.className = f >= item.frame ? "passed" : "";
  }

  // -- controls -----------------------------------------------------------------------------------
  function seek(t) { time = Math.min(duration, Math.max(0, Number(t))); draw(); }
  function tick(now) {
    if (playing) {
      if (last !== null) time += speed * (now - last) / 1000;
      last = now;
      if (time >= duration) { time = duration; playing = false; last = null; }
      draw();
    }
    requestAnimationFrame(tick);
  }
  play.addEventListener("click", function () {
    if (!playing && time >= duration) time = 0;
    playing = !playing; last = null; draw();
  });
  slider.addEventListener("input", function () { playing = false; seek(slider.value); });
  const fold = document.getElementById("fold");
  fold.addEventListener("click", function () {
    const details = document.getElementById("details");
    details.hidden = !details.hidden;
    fold.textContent = details.hidden ? "show table" : "hide table";
    fold.setAttribute("aria-expanded", String(!details.hidden));
    fit();
  });
  document.getElementById("speed").addEventListener("change", function (e) { speed = Number(e.target.value); });
  document.getElementById("layout").addEventListener("change", function (e) { layout = e.target.value; frameCamera(); draw(); });
  window.addEventListener("keydown", function (e) {
    if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
    if (e.key === " ") { e.preventDefault(); play.click(); }
    if (e.key === "ArrowRight") seek(time + 1 / fps);
    if (e.key === "ArrowLeft") seek(time - 1 / fps);
  });

  // #t=2.5 opens the page paused at 2.5 s; #play starts it playing
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.has("t")) time = Math.min(duration, Math.max(0, Number(hash.get("t")) || 0));
  playing = hash.has("play");
  fit();
  frameCamera();
  draw();
  requestAnimationFrame(function () { fit(); tick(performance.now()); });
  window.exosmc = {
    seek: seek,
    play: function () { playing = true; last = null; draw(); },
    pause: function () { playing = false; draw(); },
    setLayout: function (value) { layout = value; document.getElementById("layout").value = value; frameCamera(); draw(); },
    state: function () { return {time: time, frame: frameAt(time), playing: playing, frames: F, layout: layout}; },
    render: function () { viewer.render(); return true; },
    cuffColor: function (track, name) { // the colour its force gives a cuff now, "#rrggbb"
      const mats = tracks[track].cuffMaterials[name];
      return mats ? "#" + mats[0].color.getHexString() : null;
    },
    ready: true,
  };
})();
