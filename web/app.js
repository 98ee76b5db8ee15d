// The live page (README "The live page"). It only reads: the status comes over a
// WebSocket (/ws) or, when that is down, from /api/status; the model of a running
// job from /api/live/*, a finished job's from its folder (/jobs/ID/model/model.glb
// and report.json). What the tests check is mirrored in window.thermocell and in
// data- attributes of <body>.
"use strict";

const page = {
  status: null,
  model: { source: "", job: "", fields: 0, layers: [] },
  defects: [],
  focused: null,
  errors: [],
};
window.thermocell = page;
// Where the view looks, for the browser tests: [x, y, z] in mm.
page.view_target = () => view.controls.target.toArray();

const $ = (id) => document.getElementById(id);
const text = (id, value) => { $(id).textContent = value; };
const fmt = (x, digits) => (typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "-");

function note_error(what) {
  page.errors.push(what);
  if (page.errors.length > 20) page.errors.shift();
  console.warn(what);
}

// ---------------------------------------------------------------- the 3D view

const view = {
  renderer: null, scene: null, camera: null, controls: null,
  meshes: [],      // one per layer, the one shown visible
  markers: null,   // the defects
  overlays: null,  // a finished job's CAD overlays
  bounds: null,
};

function init_view() {
  const box = $("view");
  view.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  view.renderer.setPixelRatio(window.devicePixelRatio || 1);
  view.renderer.setSize(box.clientWidth, box.clientHeight);
  box.appendChild(view.renderer.domElement);
  view.scene = new THREE.Scene();
  view.scene.background = new THREE.Color(0xdde3e8);
  view.camera = new THREE.PerspectiveCamera(35, box.clientWidth / box.clientHeight, 1, 1e6);
  view.camera.up.set(0, 0, 1);
  view.controls = new THREE.OrbitControls(view.camera, view.renderer.domElement);
  view.markers = new THREE.Group();
  view.scene.add(view.markers);
  view.overlays = new THREE.Group();
  view.scene.add(view.overlays);
  window.addEventListener("resize", () => {
    view.renderer.setSize(box.clientWidth, box.clientHeight);
    view.camera.aspect = box.clientWidth / box.clientHeight;
    view.camera.updateProjectionMatrix();
  });
  // Drawn when something changed, not at the display's rate: a plant PC or a
  // tablet left on the page all day should not spend a core on it.
  view.controls.addEventListener("change", request_render);
  window.addEventListener("resize", request_render);
}

let render_pending = false;
function request_render() {
  if (render_pending) return;
  render_pending = true;
  requestAnimationFrame(() => {
    render_pending = false;
    view.renderer.render(view.scene, view.camera);
    document.body.dataset.rendered = String(Number(document.body.dataset.rendered || 0) + 1);
  });
}

function clear_model() {
  for (const m of view.meshes) {
    view.scene.remove(m);
    if (m.geometry) m.geometry.dispose();
  }
  view.meshes = [];
  while (view.markers.children.length) view.markers.remove(view.markers.children[0]);
  while (view.overlays.children.length) view.overlays.remove(view.overlays.children[0]);
  view.bounds = null;
}

// Looks at the whole part from above its middle, the first time a model shows.
function frame_all(object) {
  const box = new THREE.Box3().setFromObject(object);
  if (box.isEmpty()) return;
  view.bounds = box;
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  view.controls.target.copy(centre);
  view.camera.position.set(centre.x - 0.2 * size, centre.y - 0.6 * size, centre.z + 1.1 * size);
  view.camera.near = size / 1000;
  view.camera.far = size * 20;
  view.camera.updateProjectionMatrix();
  view.controls.update();
  request_render();
}

function surface_material() {
  // Unlit: the colour on screen is the legend's colour, whatever the light.
  return new THREE.MeshBasicMaterial({ vertexColors: THREE.VertexColors, side: THREE.DoubleSide });
}

function show_layer(index) {
  view.meshes.forEach((m, i) => { m.visible = i === index; });
  request_render();
  const layer = page.model.layers[index];
  if (!layer) return;
  text("legend-min", fmt(-layer.range_deg, 2) + " deg");
  text("legend-max", "+" + fmt(layer.range_deg, 2) + " deg");
  text("legend-depth", "layer at " + fmt(layer.depth_mm, 2) + " mm depth (" + layer.frequency_hz + " Hz)");
  document.body.dataset.layer = String(index);
}

function fill_layer_choice() {
  const select = $("layer");
  const keep = Number(select.value || 0);
  select.innerHTML = "";
  page.model.layers.forEach((l, i) => {
    const option = document.createElement("option");
    option.value = String(i);
    option.textContent = fmt(l.depth_mm, 2) + " mm (" + l.frequency_hz + " Hz)";
    select.appendChild(option);
  });
  select.value = String(Math.min(keep, Math.max(0, page.model.layers.length - 1)));
  show_layer(Number(select.value));
}

// ------------------------------------------------------ a running job's model

const live = { job: "", fields: -1, geometry: null, busy: false };

async function fetch_ok(url, kind) {
  const r = await fetch(url, { cache: "no-store" });
  if (!r.ok) throw new Error(url + ": HTTP " + r.status);
  return kind === "json" ? r.json() : r.arrayBuffer();
}

async function update_live_model() {
  if (live.busy) return;
  live.busy = true;
  try {
    const info = await fetch_ok("/api/live/model.json", "json");
    if (info.job === live.job && info.fields === live.fields) return;
    if (info.job !== live.job || !live.geometry) {
      const bytes = await fetch_ok("/api/live/mesh.bin");
      const positions = new Float32Array(bytes, 0, info.vertices * 3);
      const indices = new Uint32Array(bytes, info.vertices * 12, info.triangles * 3);
      clear_model();
      live.geometry = new THREE.BufferGeometry();
      live.geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
      live.geometry.setIndex(new THREE.BufferAttribute(indices, 1));
      live.job = info.job;
    }
    const colours = [];
    for (let i = 0; i < info.layers.length; ++i) colours.push(new Uint8Array(await fetch_ok("/api/live/layer/" + i + ".rgb")));
    clear_model_meshes_only();
    colours.forEach((rgb) => {
      const g = live.geometry.clone();
      g.setAttribute("color", new THREE.BufferAttribute(rgb, 3, true));
      const mesh = new THREE.Mesh(g, surface_material());
      view.scene.add(mesh);
      view.meshes.push(mesh);
    });
    const first = live.fields < 0 || !view.bounds;
    live.fields = info.fields;
    page.model = { source: "live", job: info.job, fields: info.fields, layers: info.layers };
    if (first && view.meshes.length) frame_all(view.meshes[0]);
    fill_layer_choice();
    text("model-source", "of job " + info.job + ", " + info.fields + " field" + (info.fields === 1 ? "" : "s") + " so far");
    const unseen = count_grey(colours[0]);
    text("coverage", "measured so far: " + fmt(100 * (1 - unseen / info.vertices), 1) + " % of the vertices (grey: not yet)");
    document.body.dataset.modelSource = "live";
    document.body.dataset.fieldsShown = String(info.fields);
    show_field_images(info);
  } catch (e) {
    if (!String(e).includes("HTTP 404")) note_error("live model: " + e);
  } finally {
    live.busy = false;
  }
}

function clear_model_meshes_only() {
  for (const m of view.meshes) {
    view.scene.remove(m);
    m.geometry.dispose();
  }
  view.meshes = [];
}

function count_grey(rgb) {
  let n = 0;
  if (!rgb) return 0;
  for (let i = 0; i + 2 < rgb.length; i += 3) if (rgb[i] === 128 && rgb[i + 1] === 128 && rgb[i + 2] === 128) ++n;
  return n;
}

function show_field_images(info) {
  text("last-field", info.last_field >= 0 ? "(field " + info.last_field + ")" : "");
  const box = $("field-images");
  box.innerHTML = "";
  info.field_images.forEach((name, i) => {
    const figure = document.createElement("figure");
    const img = document.createElement("img");
    img.src = "/api/live/field/" + i + ".png?f=" + info.fields;
    img.alt = name;
    const caption = document.createElement("figcaption");
    caption.textContent = name;
    figure.appendChild(img);
    figure.appendChild(caption);
    box.appendChild(figure);
  });
}

// ------------------------------------------------------ a finished job's model

const shown = { job: "" };

async function show_job(id) {
  if (shown.job === id) return;
  shown.job = id;
  try {
    const report = await fetch_ok("/jobs/" + encodeURIComponent(id) + "/report.json", "json");
    const gltf = await new Promise((resolve, reject) =>
      new THREE.GLTFLoader().load("/jobs/" + encodeURIComponent(id) + "/model/model.glb", resolve, undefined, reject));
    clear_model();
    live.job = "";
    live.geometry = null;
    const layers = [], overlays = [];
    gltf.scene.traverse((o) => {
      if (o.isMesh && o.userData && o.userData.scalar !== undefined) {
        o.material = surface_material();
        layers.push({ mesh: o, range_deg: o.userData.legend_max, depth_mm: o.userData.depth_mm });
      } else if ((o.isLine || o.isPoints) && o.parent) {
        overlays.push(o);  // the plan's CAD overlays, in their own colour
      }
    });
    layers.sort((a, b) => a.depth_mm - b.depth_mm);
    // Into the view's own lists, so that clear_model removes them.
    view.meshes = layers.map((l) => l.mesh);
    for (const o of view.meshes) view.scene.add(o);
    for (const o of overlays) view.overlays.add(o);
    page.model = {
      source: "job", job: id, fields: (report.fields || []).length,
      layers: layers.map((l, i) => ({ range_deg: l.range_deg, depth_mm: l.depth_mm,
        frequency_hz: report.layers && report.layers[i] ? report.layers[i].frequency_hz : "" })),
    };
    frame_all(view.meshes[0]);
    fill_layer_choice();
    show_defects(report.defects || []);
    const c = report.coverage || {};
    text("coverage", "coverage " + fmt(100 * (c.seen_fraction || 0), 1) + " %, " + (c.unseen_vertices || 0) + " vertices unseen (grey)");
    text("model-source", "of job " + id);
    document.body.dataset.modelSource = "job";
    document.body.dataset.job = id;
  } catch (e) {
    shown.job = "";
    note_error("job " + id + ": " + e);
  }
}

function show_defects(defects) {
  page.defects = defects;
  while (view.markers.children.length) view.markers.remove(view.markers.children[0]);
  const list = $("defects");
  list.innerHTML = "";
  for (const d of defects) {
    const c = d.centroid_mm;
    const radius = Math.max(2, (d.equivalent_diameter_mm || 4) / 2);
    const marker = new THREE.Mesh(new THREE.TorusGeometry(radius * 1.4, radius * 0.12, 8, 40),
                                  new THREE.MeshBasicMaterial({ color: 0x111111 }));
    marker.position.set(c[0], c[1], c[2] + 0.5);
    marker.userData.defect = d.id;
    view.markers.add(marker);
    const item = document.createElement("li");
    item.dataset.defect = String(d.id);
    const depth = d.depth_estimate && d.depth_estimate.depth_mm !== undefined
      ? fmt(d.depth_estimate.depth_mm, 2) + " ± " + fmt(d.depth_estimate.uncertainty_mm, 2) + " mm"
      : d.depth_class;
    item.textContent = "D" + d.id + ": (" + c.map((x) => fmt(x, 1)).join(", ") + ") mm, Ø " +
      fmt(d.equivalent_diameter_mm, 1) + " mm, depth " + depth + ", fields " + (d.fields || []).join(" ");
    item.addEventListener("click", () => focus_defect(d.id));
    list.appendChild(item);
  }
  text("defect-count", "(" + defects.length + ")");
  request_render();
  document.body.dataset.defectsShown = String(defects.length);
}

// Brings the defect to the middle of the view, close enough to see its outline.
function focus_defect(id) {
  const d = page.defects.find((x) => x.id === id);
  if (!d) return;
  const c = new THREE.Vector3(d.centroid_mm[0], d.centroid_mm[1], d.centroid_mm[2]);
  const distance = Math.max(80, 8 * (d.equivalent_diameter_mm || 10));
  const direction = view.camera.position.clone().sub(view.controls.target).normalize();
  view.controls.target.copy(c);
  view.camera.position.copy(c.clone().add(direction.multiplyScalar(distance)));
  view.camera.updateProjectionMatrix();
  view.controls.update();
  request_render();
  page.focused = id;
  document.body.dataset.focused = String(id);
  for (const li of $("defects").children) li.classList.toggle("focused", li.dataset.defect === String(id));
}

// ------------------------------------------------------------- status, jobs

function device_rows(s) {
  const d = s.devices || {};
  const rows = [];
  const up = (state) => state === "active" || state === "inactive";
  if (d.robot) rows.push(["robot", up(d.robot.state), d.robot.state + "; RSI late replies " + d.robot.rsi_late_replies +
    ", missed cycles " + d.robot.rsi_missed_cycles + ", EKI drops " + d.robot.eki_link_drops]);
  if (d.camera) {
    const fps = camera_rate(d.camera);
    rows.push(["camera", up(d.camera.state), d.camera.state + "; " + (fps === null ? "-" : fmt(fps, 1)) + " frames/s, lost " +
      d.camera.lost_last_stream + " (last stream), reconnects " + d.camera.reconnects]);
  }
  if (s.lamps) rows.push(["lamps", d.lamps ? up(d.lamps.state) : true, (d.lamps ? d.lamps.state + "; " : "") + "power " +
    fmt(s.lamps.measured_pct, 1) + " % actual / " + fmt(s.lamps.commanded_pct, 1) + " % commanded" +
    (s.lamps.over_temperature ? ", OVER TEMPERATURE" : "")]);
  if (d.projector) for (const p of d.projector.members || []) {
    rows.push(["projector " + p.name, up(p.state), p.state + (p.alignment_residual_mm !== undefined
      ? "; alignment residual " + fmt(p.alignment_residual_mm, 2) + " mm" : "") + ", errors " + p.errors]);
  }
  if (d.plc) rows.push(["PLC", up(d.plc.state) && !d.plc.heartbeat_stale, d.plc.state + (d.plc.heartbeat_stale ? "; heartbeat stale" : "; heartbeat ok")]);
  if (s.interlocks) rows.push(["interlocks", s.interlocks.door_closed && s.interlocks.safety_circuit_ok,
    "door " + (s.interlocks.door_closed ? "closed" : "OPEN") + ", safety circuit " + (s.interlocks.safety_circuit_ok ? "ok" : "OPEN")]);
  return rows;
}

// Frames per second from the camera's completed-buffer count between two statuses.
const rate = { frames: null, at: 0, fps: null };
function camera_rate(camera) {
  const now = performance.now();
  if (rate.frames !== null && now - rate.at > 900) {
    rate.fps = (camera.aravis_completed - rate.frames) / ((now - rate.at) / 1000);
    rate.frames = camera.aravis_completed;
    rate.at = now;
  } else if (rate.frames === null) {
    rate.frames = camera.aravis_completed;
    rate.at = now;
  }
  return rate.fps;
}

function is_running(state) {
  return ["Starting", "Execute", "Holding", "Held", "Unholding", "Completing", "Suspended", "Suspending", "Unsuspending"].includes(state);
}

function show_status(s) {
  page.status = s;
  const state = $("state");
  state.textContent = s.state;
  state.className = "state " + s.state;
  document.body.dataset.state = s.state;
  const field = s.current_field > 0 ? "field " + s.current_field + ", " : "";
  text("progress", s.fields_total ? field + s.fields_done + " of " + s.fields_total + " done" : "");
  text("phase", s.phase && s.phase !== "None" && s.phase !== "Idle" ? "phase " + s.phase : "");
  text("stop-reason", s.stop_reason ? "stopped: " + s.stop_reason : "");
  text("cell", s.job ? "— job " + s.job + " (" + s.plan + ")" : "");
  const body = $("devices").tBodies[0];
  body.innerHTML = "";
  for (const [name, ok, detail] of device_rows(s)) {
    const tr = body.insertRow();
    tr.className = ok ? "up" : "down";
    tr.insertCell().textContent = name;
    tr.insertCell().textContent = detail;
  }
  const running = is_running(s.state);
  if (running && s.fields_reconstructed !== undefined && s.fields_reconstructed !== live.fields) update_live_model();
  if (s.job && s.report && (s.state === "Complete" || !running)) show_job(s.job);
}

let socket_up = false;
function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onopen = () => { socket_up = true; $("connection").classList.remove("lost"); };
  ws.onmessage = (e) => {
    try { show_status(JSON.parse(e.data)); } catch (err) { note_error("status: " + err); }
  };
  ws.onclose = () => {
    socket_up = false;
    $("connection").classList.add("lost");
    text("connection", "connection to the daemon lost; retrying");
    setTimeout(connect, 2000);
  };
}

async function poll_when_socket_down() {
  if (!socket_up) {
    try { show_status(await fetch_ok("/api/status", "json")); } catch (e) { /* the socket's retry says so */ }
  }
}

let jobs_seen = "";
async function update_jobs() {
  try {
    const list = await fetch_ok("/api/jobs", "json");
    const key = JSON.stringify(list.jobs);
    if (key === jobs_seen) return;
    jobs_seen = key;
    const body = $("jobs").tBodies[0];
    body.innerHTML = "";
    for (const j of list.jobs.slice().reverse()) {
      const tr = body.insertRow();
      tr.insertCell().textContent = j.id;
      tr.insertCell().textContent = j.plan;
      tr.insertCell().textContent = j.fields_complete + " / " + j.fields_total;
      tr.insertCell().textContent = j.last_event + (j.damaged ? " (damaged: " + j.damaged + ")" : "");
      const files = tr.insertCell();
      const base = "/jobs/" + encodeURIComponent(j.id) + "/";
      for (const [label, path] of [["report.json", "report.json"], ["report.html", "report.html"], ["report.pdf", "report.pdf"], ["model.glb", "model/model.glb"]]) {
        const a = document.createElement("a");
        a.href = base + path;
        a.textContent = label;
        files.appendChild(a);
        files.appendChild(document.createTextNode(" "));
      }
      const view_link = document.createElement("a");
      view_link.href = "#";
      view_link.textContent = "view";
      view_link.addEventListener("click", (e) => { e.preventDefault(); show_job(j.id); });
      files.appendChild(view_link);
    }
    // A cell standing with no job of its own to show: the newest complete one.
    const newest = list.jobs.slice().reverse().find((j) => j.last_event === "complete");
    if (newest && !shown.job && !live.job && page.status && !is_running(page.status.state)) show_job(newest.id);
  } catch (e) {
    note_error("jobs: " + e);
  }
}

function refresh_live_image() {
  const img = $("live");
  const next = new Image();
  next.onload = () => { img.src = next.src; text("live-note", ""); };
  next.onerror = () => { text("live-note", "no camera frame yet"); };
  next.src = "/api/live/frame.png?t=" + Date.now();
}

$("layer").addEventListener("change", (e) => show_layer(Number(e.target.value)));
init_view();
connect();
update_jobs();
setInterval(poll_when_socket_down, 1000);
setInterval(update_jobs, 3000);
setInterval(() => {
  const s = page.status;
  if (!s || ["Execute", "Starting", "Holding", "Held"].includes(s.state)) refresh_live_image();
}, 400);
refresh_live_image();
