/* quadturn's 3D replay player (see quadturn/replay.py): draws what Python computed, frame by frame, with three.js.
   One clock for every run of the page; window.quadturnReplay is the API the tests drive. */
(function () {
  'use strict';
  const S = 60, POS = 1, QUAT = 4, PTS = 8, CON = 56;
  const CONTACT = 0xff9900, SWING = 0x666666, LINK = 0x3a3a3a;
  const LINK_RADIUS = [0.028, 0.02, 0.015];

  function decode(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }

  function grid(size, z) {
    // Lines every 0.5 m, cut into 0.5 m pieces: headless Chromium's software GL left out whole 30 m lines that
    // passed near or behind the camera.
    const h = Math.floor(size / 2), xs = [];
    for (let a = -h; a <= h + 1e-9; a += 0.5) {
      for (let b = -h; b < h - 1e-9; b += 0.5) xs.push(a, b, z, a, b + 0.5, z, b, a, z, b + 0.5, a, z);
    }
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(xs, 3));
    return new THREE.LineSegments(geo, new THREE.LineBasicMaterial({color: 0x8f9a8f}));
  }

  function decodeU32(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Uint32Array(bytes.buffer);
  }

  const POSE = 7, SHAPE_OPACITY = 0.35, LEG_MESH = 0x8d939a;

  function shapeGeometry(s, meshes) {
    // One shape of the file (replay.py robot_shapes) in its body's frame; DART's cylinders and capsules lie along z.
    const [a, b, c] = s.size || [];
    if (s.kind === 'box') return new THREE.BoxGeometry(a, b, c);
    if (s.kind === 'sphere') return new THREE.SphereGeometry(a, 16, 12);
    if (s.kind === 'ellipsoid') return new THREE.SphereGeometry(1, 16, 12).scale(a, b, c);
    if (s.kind === 'cylinder') return new THREE.CylinderGeometry(a, a, b, 16).rotateX(Math.PI / 2);
    if (s.kind === 'capsule') return new THREE.CapsuleGeometry(a, b, 6, 16).rotateX(Math.PI / 2);
    if (s.kind === 'mesh') return meshes[s.mesh];
    return null;
  }

  function robotShapes(own, color) {
    // The file's shapes per body (0: the trunk, 1-12: the leg bodies): visual meshes opaque, collision shapes
    // (primitives and meshes) opaque too without visual meshes, else see-through over them.
    const meshes = (own.meshes || []).map(m => {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(decode(m.v), 3));
      g.setIndex(new THREE.BufferAttribute(decodeU32(m.f), 1));
      g.computeVertexNormals();
      return g;
    });
    const hasMesh = own.shapes.some(s => s.kind === 'mesh' && s.visual);
    const bodies = [];
    for (let k = 0; k < 13; k++) bodies.push(new THREE.Group());
    for (const s of own.shapes) {
      const geo = shapeGeometry(s, meshes);
      if (!geo) continue;
      const see = hasMesh && !s.visual;
      const mat = new THREE.MeshLambertMaterial({color: s.body === 0 ? color : (s.visual ? LEG_MESH : LINK),
                                                 side: THREE.DoubleSide, transparent: see,
                                                 opacity: see ? SHAPE_OPACITY : 1, depthWrite: !see});
      const m = new THREE.Mesh(geo, mat);
      const [x, y, z, qx, qy, qz, qw] = s.pose;
      m.position.set(x, y, z);
      m.quaternion.set(qx, qy, qz, qw);
      if (s.scale) m.scale.set(...s.scale);
      bodies[s.body].add(m);
    }
    return bodies;
  }

  function setLayer(obj, layer) {
    obj.traverse(o => o.layers.set(layer));
  }

  function Player(root) {
    const cfg = JSON.parse(root.querySelector('script.qt-replay-data').textContent);
    THREE.Object3D.DefaultUp.set(0, 0, 1);
    const view = root.querySelector('.qt-view');
    const renderer = new THREE.WebGLRenderer({antialias: true});
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    view.appendChild(renderer.domElement);
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(0xeef2f6);
    const camera = new THREE.PerspectiveCamera(40, 1, 0.02, 400);
    camera.up.set(0, 0, 1);
    const sideCam = camera.clone();
    const controls = new THREE.OrbitControls(camera, renderer.domElement);
    const hemi = new THREE.HemisphereLight(0xffffff, 0x8a8f8a, 0.75);
    hemi.position.set(0, 0, 1);
    const sun = new THREE.DirectionalLight(0xffffff, 0.55);
    sun.position.set(3, -4, 8);
    scene.add(hemi, sun);
    const lights = [hemi, sun];

    const ground0 = cfg.terrains.length ? cfg.terrains[0].ground_top : 0;
    for (const ter of cfg.terrains) {
      const g = new THREE.Group(), top = ter.ground_top, size = Math.min(ter.ground_size || 40, 30);
      const plane = new THREE.Mesh(new THREE.PlaneGeometry(size, size),
                                   new THREE.MeshLambertMaterial({color: 0xa9b4a9}));
      plane.position.z = top;
      g.add(plane, grid(size, top + 0.0005));
      for (const [c, s, yaw] of ter.boxes || []) {
        const box = new THREE.Mesh(new THREE.BoxGeometry(s[0], s[1], s[2]),
                                   new THREE.MeshLambertMaterial({color: 0xbf8c59}));
        box.position.set(c[0], c[1], c[2]);
        box.rotation.z = yaw;
        box.add(new THREE.LineSegments(new THREE.EdgesGeometry(box.geometry),
                                       new THREE.LineBasicMaterial({color: 0x7a5530})));
        g.add(box);
      }
      const single = ter.runs.length === 1 && cfg.terrains.length > 1;
      setLayer(g, single ? ter.runs[0] + 1 : 0);
      if (!single) g.traverse(o => ter.runs.forEach(k => o.layers.enable(k + 1)));
      scene.add(g);
    }

    const unitY = new THREE.Vector3(0, 1, 0);
    const runs = cfg.runs.map((r, k) => {
      const a = decode(r.data), n = a.length / S, times = new Float64Array(n);
      for (let i = 0; i < n; i++) times[i] = a[i * S];
      const color = new THREE.Color(r.color), g = new THREE.Group();
      const [tx, ty, tz] = r.trunk || cfg.trunk, fr = r.foot_radius || cfg.foot_radius;
      const [cx, cy, cz] = r.trunk_centre || [0, 0, 0];
      const trunk = new THREE.Mesh(new THREE.BoxGeometry(tx, ty, tz).translate(cx, cy, cz),
                                   new THREE.MeshLambertMaterial({color}));
      trunk.add(new THREE.LineSegments(new THREE.EdgesGeometry(trunk.geometry),
                                       new THREE.LineBasicMaterial({color: 0x222222})));
      const nose = new THREE.Mesh(new THREE.BoxGeometry(0.07, ty * 0.6, 0.004),
                                  new THREE.MeshBasicMaterial({color: 0xffffff}));
      nose.position.set(cx + tx / 2 - 0.05, cy, cz + tz / 2 + 0.002);
      trunk.add(nose);
      g.add(trunk);
      const own = r.robot && cfg.robots && cfg.robots[r.robot];
      const bodyObjs = own ? robotShapes(own, color) : null, bodies = own ? decode(r.bodies) : null;
      if (bodyObjs) {
        trunk.material.visible = false;  // the file's own trunk shapes instead of the box (its edges stay)
        bodyObjs.forEach(b => trunk.add(b));
      }
      const linkMat = new THREE.MeshLambertMaterial({color: LINK});
      const padMat = new THREE.MeshBasicMaterial({color: CONTACT, transparent: true, opacity: 0.8});
      const links = [], joints = [], feet = [], pads = [];
      for (let l = 0; l < 4; l++) {
        for (let m = 0; m < 3; m++) {
          const c = new THREE.Mesh(new THREE.CylinderGeometry(LINK_RADIUS[m], LINK_RADIUS[m], 1, 12), linkMat);
          links.push(c);
          g.add(c);
        }
        for (let m = 0; m < 3; m++) {
          const s = new THREE.Mesh(new THREE.SphereGeometry(m === 0 ? 0.03 : 0.022, 14, 10), linkMat);
          joints.push(s);
          g.add(s);
        }
        const f = new THREE.Mesh(new THREE.SphereGeometry(fr, 16, 12),
                                 new THREE.MeshLambertMaterial({color: SWING}));
        feet.push(f);
        const pad = new THREE.Mesh(new THREE.RingGeometry(fr * 1.3, fr * 2.2, 24), padMat);
        pads.push(pad);
        g.add(f, pad);
      }
      const path = new Float32Array(3 * n);
      for (let i = 0; i < n; i++) {
        path[3 * i] = a[i * S + POS];
        path[3 * i + 1] = a[i * S + POS + 1];
        path[3 * i + 2] = ground0 + 0.004;
      }
      const pg = new THREE.BufferGeometry();
      pg.setAttribute('position', new THREE.BufferAttribute(path, 3));
      const trail = new THREE.Line(pg, new THREE.LineBasicMaterial({color}));
      g.add(trail);
      if (r.circle) {
        const [cx, cy, rad] = r.circle, pts = [];
        for (let i = 0; i <= 256; i++) {
          const th = 2 * Math.PI * i / 256;
          pts.push(new THREE.Vector3(cx + rad * Math.cos(th), cy + rad * Math.sin(th), ground0 + 0.003));
        }
        const circle = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts),
                                      new THREE.LineDashedMaterial({color, dashSize: 0.08, gapSize: 0.06}));
        circle.computeLineDistances();
        g.add(circle);
      }
      setLayer(g, k + 1);
      scene.add(g);
      const end = n ? times[n - 1] : 0;
      return {cfg: r, a, n, times, trunk, fr, bodyObjs, bodies, links, joints, feet, pads, trail, index: 0, end,
              endRun: typeof r.end_s === 'number' ? r.end_s : end, target: new THREE.Vector3()};
    });
    lights.forEach(l => runs.forEach((r, k) => l.layers.enable(k + 1)));

    const duration = Math.max(0, ...runs.map(r => r.end));
    const minRate = Math.max(1, ...runs.map(r => r.cfg.rate || 30));
    const st = {t: 0, playing: false, speed: 1, follow: runs.length ? 0 : -1, side: false, dirty: true};
    const el = name => root.querySelector(name);
    const playBtn = el('.qt-play'), speedSel = el('.qt-speed'), slider = el('.qt-time'), clock = el('.qt-clock');
    const camSel = el('.qt-camera'), sideBox = el('.qt-side');
    slider.max = String(duration);
    slider.step = String(1 / minRate);

    const qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
    const va = new THREE.Vector3(), vb = new THREE.Vector3(), dir = new THREE.Vector3();
    const pts = new Float64Array(48);

    function frameAt(run, t) {
      const {times, n} = run;
      if (t >= times[n - 1]) return [n - 1, 0];
      if (t <= times[0]) return [0, 0];
      let lo = 0, hi = n - 1;
      while (hi - lo > 1) {
        const mid = (lo + hi) >> 1;
        if (times[mid] <= t) lo = mid; else hi = mid;
      }
      return [lo, (t - times[lo]) / (times[hi] - times[lo])];
    }

    function pose(run, t) {
      if (!run.n) return;
      const [i, u] = frameAt(run, t), a = run.a, o = i * S, p = u > 0 ? o + S : o;
      run.index = i;
      run.trunk.position.set(a[o + POS] + u * (a[p + POS] - a[o + POS]), a[o + POS + 1] + u * (a[p + POS + 1] -
                             a[o + POS + 1]), a[o + POS + 2] + u * (a[p + POS + 2] - a[o + POS + 2]));
      qa.set(a[o + QUAT], a[o + QUAT + 1], a[o + QUAT + 2], a[o + QUAT + 3]);
      qb.set(a[p + QUAT], a[p + QUAT + 1], a[p + QUAT + 2], a[p + QUAT + 3]);
      run.trunk.quaternion.slerpQuaternions(qa, qb, u);
      if (run.bodyObjs) {
        const b = run.bodies, bo = i * 12 * POSE, bp = (u > 0 ? i + 1 : i) * 12 * POSE;
        for (let k = 0; k < 12; k++) {
          const o1 = bo + k * POSE, o2 = bp + k * POSE, obj = run.bodyObjs[k + 1];
          obj.position.set(b[o1] + u * (b[o2] - b[o1]), b[o1 + 1] + u * (b[o2 + 1] - b[o1 + 1]),
                           b[o1 + 2] + u * (b[o2 + 2] - b[o1 + 2]));
          qa.set(b[o1 + 3], b[o1 + 4], b[o1 + 5], b[o1 + 6]);
          qb.set(b[o2 + 3], b[o2 + 4], b[o2 + 5], b[o2 + 6]);
          obj.quaternion.slerpQuaternions(qa, qb, u);
        }
      }
      for (let j = 0; j < 48; j++) pts[j] = a[o + PTS + j] + u * (a[p + PTS + j] - a[o + PTS + j]);
      for (let l = 0; l < 4; l++) {
        for (let m = 0; m < 3; m++) {
          const b = 12 * l + 3 * m;
          va.set(pts[b], pts[b + 1], pts[b + 2]);
          vb.set(pts[b + 3], pts[b + 4], pts[b + 5]);
          const link = run.links[3 * l + m];
          dir.subVectors(vb, va);
          const len = dir.length();
          link.position.addVectors(va, vb).multiplyScalar(0.5);
          if (len > 1e-9) link.quaternion.setFromUnitVectors(unitY, dir.divideScalar(len));
          link.scale.set(1, Math.max(len, 1e-6), 1);
          link.visible = len > 1e-6;
          run.joints[3 * l + m].position.copy(va);
        }
        run.feet[l].position.set(pts[12 * l + 9], pts[12 * l + 10], pts[12 * l + 11]);
        const c = a[(u < 0.5 ? o : p) + CON + l] > 0.5;
        run.feet[l].material.color.setHex(c ? CONTACT : SWING);
        run.pads[l].visible = c;
        run.pads[l].position.set(pts[12 * l + 9], pts[12 * l + 10], pts[12 * l + 11] - run.fr + 0.002);
      }
      run.trail.geometry.setDrawRange(0, i + 1);
      run.target.set(run.trunk.position.x, run.trunk.position.y, ground0 + 0.25);
    }

    function fmt(t) {
      return t.toFixed(2);
    }

    function update() {
      runs.forEach(r => pose(r, st.t));
      if (st.follow >= 0 && runs[st.follow]) {
        dir.subVectors(runs[st.follow].target, controls.target);
        camera.position.add(dir);
        controls.target.add(dir);
        controls.update();
      }
      clock.textContent = `t = ${fmt(st.t)} s / ${fmt(duration)} s`;
      plotCursor();
      if (document.activeElement !== slider) slider.value = String(st.t);
      root.querySelectorAll('.qt-status').forEach(s => {
        const r = runs[+s.dataset.run];
        const ended = r && r.cfg.status !== 'completed' && st.t >= r.endRun;
        s.textContent = !ended ? '' : st.t > r.endRun && st.t <= r.end && r.end > r.endRun
          ? `— ${r.cfg.end}; after it: motors off (replay only)` : `— ${r.cfg.end}`;
      });
    }

    function resize() {
      const w = view.clientWidth, h = view.clientHeight;
      renderer.setSize(w, h, true);
      st.dirty = true;
    }

    function render() {
      const w = view.clientWidth, h = view.clientHeight;
      if (!st.side || runs.length < 2) {
        camera.aspect = w / h;
        camera.updateProjectionMatrix();
        camera.layers.enableAll();
        renderer.setScissorTest(false);
        renderer.setViewport(0, 0, w, h);
        renderer.render(scene, camera);
        return;
      }
      const vw = w / runs.length;
      renderer.setScissorTest(true);
      runs.forEach((r, k) => {
        sideCam.copy(camera);
        if (st.follow >= 0) sideCam.position.add(dir.subVectors(r.target, controls.target));
        sideCam.aspect = vw / h;
        sideCam.updateProjectionMatrix();
        sideCam.layers.set(0);
        sideCam.layers.enable(k + 1);
        renderer.setViewport(k * vw, 0, vw, h);
        renderer.setScissor(k * vw, 0, vw, h);
        renderer.render(scene, sideCam);
      });
      renderer.setScissorTest(false);
    }

    function cursorLayer(gd) {
      if (!gd._qtCursor) {
        const layer = document.createElement('div');
        layer.className = 'qt-cursor-layer';
        layer.style.cssText = 'position:absolute;left:0;top:0;width:0;height:0;pointer-events:none;z-index:5';
        gd.style.position = 'relative';
        gd.appendChild(layer);
        gd._qtCursor = layer;
        if (gd.on) gd.on('plotly_relayout', plotCursor);
      }
      return gd._qtCursor;
    }

    function marker(layer, k, css) {
      let m = layer.children[k];
      if (!m) {
        m = document.createElement('div');
        m.className = 'qt-cursor';
        layer.appendChild(m);
      }
      m.style.cssText = css;
      return m;
    }

    function plotCursor() {
      // A line at the replay's time on the time plots, a dot per run on the top view: HTML over the plot, placed
      // with the plot's axes (a plotly relayout per frame would redraw the figures).
      for (const link of cfg.plots) {
        const gd = document.getElementById(link.id), fl = gd && gd._fullLayout;
        if (!fl || !fl.xaxis || !fl.yaxis || !fl._size) continue;
        const layer = cursorLayer(gd), xa = fl.xaxis, ya = fl.yaxis, sz = fl._size;
        if (link.kind === 'time') {
          const x = xa._offset + xa.l2p(st.t), shown = x >= sz.l - 0.5 && x <= sz.l + sz.w + 0.5;
          const m = marker(layer, 0, `position:absolute;left:${x - 0.75}px;top:${sz.t}px;width:1.5px;` +
                           `height:${sz.h}px;background:#333;display:${shown ? 'block' : 'none'}`);
          m.dataset.t = String(st.t);
        } else {
          runs.forEach((r, k) => {
            const p = r.trunk.position, x = xa._offset + xa.l2p(p.x), y = ya._offset + ya.l2p(p.y);
            const shown = x >= sz.l && x <= sz.l + sz.w && y >= sz.t && y <= sz.t + sz.h;
            const m = marker(layer, k, `position:absolute;left:${x - 6}px;top:${y - 6}px;width:12px;height:12px;` +
                             `border-radius:50%;box-sizing:border-box;border:2px solid #111;background:${r.cfg.color};` +
                             `display:${shown ? 'block' : 'none'}`);
            m.dataset.t = String(st.t);
          });
        }
      }
    }

    function setTime(t) {
      st.t = Math.min(Math.max(Number(t) || 0, 0), duration);
      st.dirty = true;
    }

    let last = null;
    function play() {
      if (st.t >= duration) setTime(0);
      last = null;
      st.playing = true;
      playBtn.textContent = '❚❚ pause';
    }

    function pause() {
      st.playing = false;
      playBtn.textContent = '▶ play';
    }

    function tick(now) {
      if (st.playing) {
        if (last !== null) setTime(st.t + Math.min(now - last, 1000) / 1000 * st.speed);
        if (st.t >= duration) pause();
      }
      last = now;
      if (st.dirty) {
        st.dirty = false;
        update();
        render();
      }
      requestAnimationFrame(tick);
    }

    playBtn.addEventListener('click', () => (st.playing ? pause() : play()));
    speedSel.addEventListener('change', () => { st.speed = Number(speedSel.value) || 1; });
    slider.addEventListener('input', () => { pause(); setTime(slider.value); });
    function overview() {
      // Fixed, from above and behind the start, framing every run's path and desired circle.
      const box = new THREE.Box3();
      for (const r of runs) {
        r.trail.geometry.computeBoundingBox();
        box.union(r.trail.geometry.boundingBox);
        if (r.cfg.circle) {
          const [cx, cy, rad] = r.cfg.circle;
          box.expandByPoint(new THREE.Vector3(cx - rad, cy - rad, ground0));
          box.expandByPoint(new THREE.Vector3(cx + rad, cy + rad, ground0));
        }
      }
      if (box.isEmpty()) return;
      const c = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3());
      const d = 0.5 * Math.max(size.x, size.y, 1) / Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
      controls.target.set(c.x, c.y, ground0);
      camera.position.set(c.x, c.y - 0.75 * d, ground0 + 0.9 * d);
      controls.update();
    }

    function setCamera(value) {
      st.follow = Number(value);
      if (st.follow === -2) overview();
      camSel.value = String(st.follow);
      st.dirty = true;
    }

    camSel.addEventListener('change', () => setCamera(camSel.value));
    renderer.domElement.tabIndex = 0;
    renderer.domElement.addEventListener('keydown', ev => {
      const step = runs.length && runs[0].cfg.rate ? 1 / runs[0].cfg.rate : 0.033;
      if (ev.key === ' ') st.playing ? pause() : play();
      else if (ev.key === 'ArrowRight' || ev.key === 'ArrowLeft') {
        pause();
        setTime(st.t + (ev.key === 'ArrowRight' ? step : -step));
      } else return;
      ev.preventDefault();
    });
    if (sideBox) sideBox.addEventListener('change', () => { st.side = sideBox.checked; st.dirty = true; });
    controls.addEventListener('change', () => { st.dirty = true; });
    window.addEventListener('resize', resize);

    const start = runs.length ? runs[0] : null;
    if (start) {
      pose(start, 0);
      controls.target.copy(start.target);
      const yaw = 2 * Math.atan2(start.trunk.quaternion.z, start.trunk.quaternion.w);
      camera.position.set(start.target.x - 1.9 * Math.cos(yaw) + 1.1 * Math.sin(yaw),
                          start.target.y - 1.9 * Math.sin(yaw) - 1.1 * Math.cos(yaw), start.target.z + 1.2);
      controls.update();
    }
    resize();

    function linkPlots() {
      if (typeof Plotly === 'undefined') return;
      for (const link of cfg.plots) {
        const gd = document.getElementById(link.id);
        if (!gd || !gd.on) continue;
        gd.on('plotly_click', ev => {
          const p = ev && ev.points && ev.points[0];
          const x = p && (link.kind === 'time' ? p.x : p.customdata);
          if (typeof x === 'number' && isFinite(x)) {
            pause();
            setTime(x);
          }
        });
      }
      plotCursor();
    }
    if (document.readyState === 'complete') linkPlots(); else window.addEventListener('load', linkPlots);

    const api = {
      duration, runs: runs.length,
      setTime(t) { setTime(t); st.dirty = false; update(); render(); },
      time: () => st.t,
      play, pause,
      playing: () => st.playing,
      setSpeed(s) { st.speed = Number(s) || 1; speedSel.value = String(st.speed); },
      setCamera(mode) { setCamera({fixed: -1, overview: -2}[mode] ?? (Number(mode) || 0)); },
      setSideBySide(on) { st.side = !!on; if (sideBox) sideBox.checked = st.side; st.dirty = true; },
      frames: k => runs[k].n,
      frameTime: (k, i) => runs[k].times[i],
      trunk(k) {
        const r = runs[k], p = r.trunk.position, q = r.trunk.quaternion;
        const up = new THREE.Vector3(0, 0, 1).applyQuaternion(q);
        return {pos: [p.x, p.y, p.z], quat: [q.x, q.y, q.z, q.w], tilt: Math.acos(Math.max(-1, Math.min(1, up.z))),
                index: r.index};
      },
      project(k, point) {
        // Page pixel of a world point (default: run k's trunk) through the camera of the overlaid view.
        const v = (point ? new THREE.Vector3(...point) : runs[k].trunk.position.clone()).project(camera);
        const rect = renderer.domElement.getBoundingClientRect();
        return {x: rect.left + (v.x + 1) / 2 * rect.width, y: rect.top + (1 - v.y) / 2 * rect.height, z: v.z,
                left: rect.left, top: rect.top, width: rect.width, height: rect.height};
      },
      shapes: k => (runs[k].bodyObjs ? runs[k].bodyObjs.reduce((n, b) => n + b.children.length, 0) : 0),
      seeThrough: k => (runs[k].bodyObjs ? runs[k].bodyObjs.reduce(
        (n, b) => n + b.children.filter(c => c.material.transparent).length, 0) : 0),
      canvas: renderer.domElement, scene, camera,
      ready: true,
    };
    requestAnimationFrame(tick);
    return api;
  }

  const roots = document.querySelectorAll('.qt-replay');
  const players = [];
  roots.forEach(root => {
    try {
      players.push(Player(root));
    } catch (e) {
      root.querySelector('.qt-view').textContent = `The 3D replay needs WebGL: ${e.message}`;
      throw e;
    }
  });
  window.quadturnReplay = players[0];
})();
