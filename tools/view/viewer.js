// The page lasernet-view writes: a sweep's points in 3-D, its detections with the Laplace regions of
// their corners, truth and labels as outlines, a side list, the range image as a strip. Reads the
// data lasernet-view embeds as window.LASERNET_VIEW (docs/viewer-format.md) and draws with the
// bundled three.js (global THREE). window.lasernetViewer is what the browser test asks.
(function () {
  'use strict';
  const data = window.LASERNET_VIEW;
  // |dx|/b_along + |dy|/b_across <= r holds probability 1 - exp(-r)(1 + r) under a product of two
  // Laplaces (the sum of two unit exponentials is Gamma(2, 1)); these r give 50% and 90%.
  const REGION_RADII = [{mass: 0.5, r: 1.6783469900166603}, {mass: 0.9, r: 3.8897201698674286}];
  const BOX_HEIGHTS = {vehicle: 1.6, bike: 1.7, pedestrian: 1.8};
  const TRUTH_COLOUR = 0xffffff, LABEL_COLOUR = 0x9a9a9a, SELECTED_COLOUR = 0xff00ff;
  const ground = -data.sensor_height;

  const view = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({antialias: false, preserveDrawingBuffer: true});
  renderer.setPixelRatio(1);
  renderer.setClearColor(0x101418);
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const perspective = new THREE.PerspectiveCamera(55, 1, 0.1, 1000);
  const topDown = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.1, 1000);
  perspective.up.set(0, 0, 1);
  topDown.up.set(1, 0, 0);  // x (forward) points up the screen in the top-down view

  const state = {
    sweep: 0, mode: data.start_mode || 'top', colourBy: 'height', selected: -1,
    orbit: {azimuth: Math.PI, elevation: 0.6, distance: 45, target: new THREE.Vector3(15, 0, ground)},
    top: {centre: new THREE.Vector2(20, 0), halfHeight: 40},
    content: null, boxes: [],
  };

  function classColour(name) {
    const c = data.classes[name];
    return c === undefined ? 0xcccccc : parseInt(c.slice(1), 16);
  }

  function decode(base64, Type) {
    const bytes = Uint8Array.from(atob(base64), (ch) => ch.charCodeAt(0));
    return new Type(bytes.buffer);
  }

  // Height from the ground up to 4 m, or intensity 0-1, on a blue-cyan-yellow ramp.
  function ramp(t) {
    t = Math.min(Math.max(t, 0), 1);
    return [Math.min(1, 2 * t) * 0.9, 0.35 + 0.6 * t, 0.95 - 0.75 * t];
  }

  function pointCloud(sweep) {
    const positions = decode(sweep.points.xyz_cm, Int16Array);
    const intensity = decode(sweep.points.intensity_u8, Uint8Array);
    const n = intensity.length;
    const xyz = new Float32Array(3 * n), rgb = new Float32Array(3 * n);
    for (let i = 0; i < n; ++i) {
      for (let k = 0; k < 3; ++k) xyz[3 * i + k] = positions[3 * i + k] / 100;
      const t = state.colourBy === 'height' ? (xyz[3 * i + 2] - ground) / 4 : intensity[i] / 255;
      const c = ramp(t);
      rgb[3 * i] = c[0]; rgb[3 * i + 1] = c[1]; rgb[3 * i + 2] = c[2];
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(xyz, 3));
    geometry.setAttribute('color', new THREE.BufferAttribute(rgb, 3));
    return new THREE.Points(geometry, new THREE.PointsMaterial({size: 2, sizeAttenuation: false, vertexColors: true}));
  }

  function footprint(box) {
    const c = Math.cos(box.heading), s = Math.sin(box.heading);
    const l = box.length / 2, w = box.width / 2;
    return [[l, w], [l, -w], [-l, -w], [-l, w]].map(
        ([a, b]) => [box.center[0] + a * c - b * s, box.center[1] + a * s + b * c]);
  }

  function lineLoop(points2d, z, colour, dashed) {
    const geometry = new THREE.BufferGeometry().setFromPoints(points2d.map(([x, y]) => new THREE.Vector3(x, y, z)));
    const material = dashed ? new THREE.LineDashedMaterial({color: colour, dashSize: 0.4, gapSize: 0.3}) :
                              new THREE.LineBasicMaterial({color: colour});
    const line = new THREE.LineLoop(geometry, material);
    if (dashed) line.computeLineDistances();
    return line;
  }

  function prism(box, colour) {
    const corners = box.corners || footprint(box);
    const top = ground + (BOX_HEIGHTS[box.class] || 1.5);
    const group = new THREE.Group();
    group.add(lineLoop(corners, ground, colour, false));
    group.add(lineLoop(corners, top, colour, false));
    const verticals = [];
    for (const [x, y] of corners) verticals.push(new THREE.Vector3(x, y, ground), new THREE.Vector3(x, y, top));
    group.add(new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(verticals),
                                     new THREE.LineBasicMaterial({color: colour})));
    return group;
  }

  // The corner's 50% and 90% regions: rhombi with half-diagonals r b_along and r b_across.
  function cornerRegions(box, colour) {
    const group = new THREE.Group();
    const u = [Math.cos(box.heading), Math.sin(box.heading)], v = [-u[1], u[0]];
    box.corners.forEach(([x, y], k) => {
      const [along, across] = box.corner_scales[k];
      REGION_RADII.forEach(({r}, level) => {
        const a = r * along, b = r * across;
        const rhombus = [[x + a * u[0], y + a * u[1]], [x + b * v[0], y + b * v[1]],
                         [x - a * u[0], y - a * u[1]], [x - b * v[0], y - b * v[1]]];
        const line = lineLoop(rhombus, ground + 0.02, colour, level === 1);
        line.material.transparent = true;
        line.material.opacity = level === 0 ? 0.95 : 0.6;
        group.add(line);
      });
    });
    return group;
  }

  // An opaque disc at the centre, drawn over everything, and the heading as a line to the front.
  function centreMarker(box, colour) {
    const group = new THREE.Group();
    const disc = new THREE.Mesh(new THREE.CircleGeometry(0.35, 24),
                                new THREE.MeshBasicMaterial({color: colour, depthTest: false}));
    disc.position.set(box.center[0], box.center[1], ground + 0.05);
    disc.renderOrder = 10;
    group.add(disc);
    const front = [box.center[0] + Math.cos(box.heading) * box.length / 2,
                   box.center[1] + Math.sin(box.heading) * box.length / 2];
    group.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(
                                 [new THREE.Vector3(box.center[0], box.center[1], ground + 0.05),
                                  new THREE.Vector3(front[0], front[1], ground + 0.05)]),
                             new THREE.LineBasicMaterial({color: colour})));
    return group;
  }

  function disposeAll(object) {
    object.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.material) o.material.dispose();
    });
  }

  function build() {
    if (state.content) {
      scene.remove(state.content);
      disposeAll(state.content);
    }
    const sweep = data.sweeps[state.sweep];
    const content = new THREE.Group();
    content.add(pointCloud(sweep));
    state.boxes = [];
    (sweep.truth || []).forEach((b) => content.add(lineLoop(footprint(b), ground + 0.01, TRUTH_COLOUR, true)));
    (sweep.labels || []).forEach((b) => content.add(lineLoop(footprint(b), ground + 0.01, LABEL_COLOUR, true)));
    sweep.detections.forEach((box, i) => {
      const colour = i === state.selected ? SELECTED_COLOUR : classColour(box.class);
      const group = new THREE.Group();
      group.add(prism(box, colour));
      if (box.corner_scales) group.add(cornerRegions(box, colour));
      group.add(centreMarker(box, classColour(box.class)));
      group.userData.detection = i;
      content.add(group);
      state.boxes.push(group);
    });
    scene.add(content);
    state.content = content;
    fillPanel(sweep);
    drawStrip(sweep);
    render();
  }

  function fillPanel(sweep) {
    document.getElementById('sweep-name').textContent =
        `${sweep.name} (${state.sweep + 1} of ${data.sweeps.length})`;
    document.getElementById('summary').textContent =
        `${sweep.points.count} points, ${sweep.detections.length} detections` +
        (sweep.truth ? `, ${sweep.truth.length} true boxes` : '') +
        (sweep.calibrated === false ? ' (uncalibrated scales)' : '');
    const list = document.getElementById('detections');
    list.replaceChildren();
    sweep.detections.forEach((box, i) => {
      const item = document.createElement('li');
      item.dataset.index = i;
      if (i === state.selected) item.className = 'selected';
      const swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = data.classes[box.class] || '#ccc';
      const range = Math.hypot(box.center[0], box.center[1]);
      const scales = box.corner_scales ? box.corner_scales.flat() : [];
      const spread = scales.length ? ` b ${(scales.reduce((a, b) => a + b, 0) / scales.length).toFixed(2)} m` : '';
      item.append(swatch, `${box.class} ${box.score.toFixed(2)} at ${range.toFixed(1)} m${spread}`);
      item.addEventListener('click', () => select(i));
      list.appendChild(item);
    });
  }

  // The selected detection in full: what the JSON holds for it.
  function showDetails(box) {
    const details = document.getElementById('details');
    if (!box) {
      details.textContent = '';
      return;
    }
    const names = ['front-left', 'front-right', 'rear-right', 'rear-left'];
    const lines = [`${box.class}, score ${box.score.toFixed(3)}`,
                   `centre ${box.center[0].toFixed(2)}, ${box.center[1].toFixed(2)} m, heading ` +
                       `${(box.heading * 180 / Math.PI).toFixed(1)} deg, ${box.length.toFixed(2)} x ${box.width.toFixed(2)} m`];
    if (box.corner_scales)
      box.corner_scales.forEach(([along, across], k) =>
        lines.push(`${names[k]}: b ${along.toFixed(3)} along, ${across.toFixed(3)} across (90%: ` +
                   `${(3.8897 * along).toFixed(2)} / ${(3.8897 * across).toFixed(2)} m)`));
    details.textContent = lines.join('\n');
  }

  function select(i) {
    state.selected = state.selected === i ? -1 : i;
    const box = data.sweeps[state.sweep].detections[i];
    if (state.selected >= 0 && box) {
      state.top.centre.set(box.center[0], box.center[1]);
      state.orbit.target.set(box.center[0], box.center[1], ground);
    }
    build();
    showDetails(state.selected >= 0 ? box : null);
    const item = document.querySelector(`#detections li[data-index="${i}"]`);
    if (item) item.scrollIntoView({block: 'nearest'});
  }

  function drawStrip(sweep) {
    const canvas = document.getElementById('strip');
    const strip = sweep.range_image;
    canvas.width = strip.columns;
    canvas.height = strip.rows;
    const context = canvas.getContext('2d');
    const image = context.createImageData(strip.columns, strip.rows);
    const range = decode(strip.range_u8, Uint8Array);
    for (let i = 0; i < range.length; ++i) {
      // 0: an empty cell; 1 (near) to 255 (far).
      // The square root spreads the near metres, where most cells are, over more of the ramp.
      const c = range[i] === 0 ? [0, 0, 0] : ramp(1 - Math.sqrt((range[i] - 1) / 254)).map((x) => Math.round(255 * x));
      image.data.set([c[0], c[1], c[2], 255], 4 * i);
    }
    context.putImageData(image, 0, 0);
  }

  function activeCamera() {
    const width = view.clientWidth, height = view.clientHeight;
    if (state.mode === 'top') {
      const half = state.top.halfHeight, aspect = width / height;
      // Screen up is +x, screen right is -y (the sensor's right).
      topDown.left = -half * aspect; topDown.right = half * aspect;
      topDown.top = half; topDown.bottom = -half;
      topDown.position.set(state.top.centre.x, state.top.centre.y, 200);
      topDown.lookAt(state.top.centre.x, state.top.centre.y, 0);
      topDown.updateProjectionMatrix();
      return topDown;
    }
    const o = state.orbit;
    perspective.aspect = width / height;
    perspective.position.set(o.target.x + o.distance * Math.cos(o.elevation) * Math.cos(o.azimuth),
                             o.target.y + o.distance * Math.cos(o.elevation) * Math.sin(o.azimuth),
                             o.target.z + o.distance * Math.sin(o.elevation));
    perspective.lookAt(o.target);
    perspective.updateProjectionMatrix();
    return perspective;
  }

  function render() {
    renderer.setSize(view.clientWidth, view.clientHeight, false);
    renderer.render(scene, activeCamera());
    document.getElementById('mode').textContent = state.mode === 'top' ? 'top-down' : 'orbit';
  }

  // Mouse: drag turns the orbit camera (pans the top-down one), shift-drag or the right button pans,
  // the wheel zooms; a click on a box selects it.
  let drag = null;
  renderer.domElement.addEventListener('contextmenu', (e) => e.preventDefault());
  renderer.domElement.addEventListener('pointerdown', (e) => {
    drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2, moved: false};
  });
  window.addEventListener('pointerup', (e) => {
    if (drag && !drag.moved) pick(e);
    drag = null;
  });
  window.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
    drag.x = e.clientX; drag.y = e.clientY;
    const metresPerPixel = state.mode === 'top' ? 2 * state.top.halfHeight / view.clientHeight :
                                                  state.orbit.distance / view.clientHeight;
    if (state.mode === 'top') {
      state.top.centre.x += dy * metresPerPixel;
      state.top.centre.y += dx * metresPerPixel;
    } else if (drag.pan) {
      const a = state.orbit.azimuth;
      state.orbit.target.x += (-Math.sin(a) * dx + Math.cos(a) * dy) * metresPerPixel;
      state.orbit.target.y += (Math.cos(a) * dx + Math.sin(a) * dy) * metresPerPixel;
    } else {
      state.orbit.azimuth -= dx * 0.005;
      state.orbit.elevation = Math.min(1.55, Math.max(0.02, state.orbit.elevation + dy * 0.005));
    }
    render();
  });
  renderer.domElement.addEventListener('wheel', (e) => {
    e.preventDefault();
    const factor = Math.exp(e.deltaY * 0.001);
    if (state.mode === 'top') state.top.halfHeight = Math.min(300, Math.max(2, state.top.halfHeight * factor));
    else state.orbit.distance = Math.min(400, Math.max(2, state.orbit.distance * factor));
    render();
  }, {passive: false});

  function pick(e) {
    const rect = renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1,
                                  -((e.clientY - rect.top) / rect.height) * 2 + 1);
    const raycaster = new THREE.Raycaster();
    raycaster.setFromCamera(ndc, activeCamera());
    const hit = new THREE.Vector3();
    if (!raycaster.ray.intersectPlane(new THREE.Plane(new THREE.Vector3(0, 0, 1), -ground), hit)) return;
    const detections = data.sweeps[state.sweep].detections;
    const inside = detections.findIndex((box) => {
      const dx = hit.x - box.center[0], dy = hit.y - box.center[1];
      const c = Math.cos(box.heading), s = Math.sin(box.heading);
      return Math.abs(dx * c + dy * s) <= box.length / 2 && Math.abs(-dx * s + dy * c) <= box.width / 2;
    });
    if (inside >= 0) select(inside);
  }

  function step(delta) {
    const next = Math.min(data.sweeps.length - 1, Math.max(0, state.sweep + delta));
    if (next === state.sweep) return;
    state.sweep = next;
    state.selected = -1;
    showDetails(null);
    build();
  }

  window.addEventListener('keydown', (e) => {
    if (e.key === 'ArrowRight' || e.key === 'n') step(1);
    else if (e.key === 'ArrowLeft' || e.key === 'p') step(-1);
    else if (e.key === 't') { state.mode = state.mode === 'top' ? 'orbit' : 'top'; render(); }
    else if (e.key === 'c') { state.colourBy = state.colourBy === 'height' ? 'intensity' : 'height'; build(); }
    else return;
    e.preventDefault();
  });
  window.addEventListener('resize', render);

  window.lasernetViewer = {
    get sweep() { return state.sweep; },
    get mode() { return state.mode; },
    get selected() { return state.selected; },
    boxCount: () => state.boxes.length,
    classColour: (name) => '#' + classColour(name).toString(16).padStart(6, '0'),
    // Where a ground-level point (sensor frame) is drawn, in CSS pixels from the canvas's top left.
    screenOf(x, y) {
      const p = new THREE.Vector3(x, y, ground).project(activeCamera());
      const rect = renderer.domElement.getBoundingClientRect();
      return {x: rect.left + (p.x + 1) / 2 * rect.width, y: rect.top + (1 - p.y) / 2 * rect.height};
    },
    step, select,
    // Draws the scene once more; for timing, finishes the GPU's work before it returns.
    render(finish) {
      render();
      if (finish) renderer.getContext().readPixels(0, 0, 1, 1, 0x1908, 0x1401, new Uint8Array(4));
    },
  };
  build();
})();
