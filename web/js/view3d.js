// The grains in 3D over time: spheres at true size (one instanced mesh, so thousands stay
// smooth), the box, the bed and an arrow along the flow; a time slider, play and pause, and
// camera buttons (also the arrow keys, + and - on the picture). three.js is Debian's
// libjs-three, served by the service; where it is missing the view says so.
import * as api from "./api.js";
import { short } from "./format.js";
import { colourKey, grainColours, viridis } from "./plot.js";
import { FramePlayer } from "./player.js";

export const THREE_URL = "/vendor/three/three.module.js";
const GRAIN = "#D55E00"; // one size and density: one colour, as the preview draws grains
const SAND = "#c9b27c";
const FLOW = "#0072B2";
const BACKGROUND = "#f4f8fb";
const FOV = 35; // degrees
const HOME = { azimuth: -1.1, elevation: 0.45, zoom: 1 }; // looking across the flow, from above
const TURN = Math.PI / 12;

let three = null;

// The three.js module, loaded once; null (and the reason) where the service has none.
async function loadThree() {
  three ??= import(THREE_URL).then(
    (THREE) => ({ THREE }),
    (e) => ({ THREE: null, why: e.message }),
  );
  return three;
}

// base64 little-endian float32, as the service's /frames answer writes arrays
function floats(text) {
  const bin = atob(text);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Float32Array(bytes.buffer);
}

// The flow's direction along x (+1, -1) or 0 for still water, and its words.
function flowOf(flow) {
  const f = flow || {};
  if (f.profile === "still") return { sign: 0, words: "still water (no flow arrow)" };
  if (["uniform", "linear", "power"].includes(f.profile)) {
    const sign = Math.sign(f.velocity || 0);
    if (!sign) return { sign: 0, words: `${f.profile} profile with U = 0 m/s (no flow arrow)` };
    return { sign, words: `the flow (${f.profile} profile, U = ${short(f.velocity)} m/s) runs along ${sign > 0 ? "+x" : "-x"}` };
  }
  if (f.profile === "table") return { sign: 1, words: "the flow (table profile) runs along x" };
  return { sign: 1, words: `the flow (log profile, u* = ${short(f.shear_velocity ?? 0)} m/s) runs along +x` };
}

// A solid arrow along the flow above the box's front edge: half the box long, centred on it.
function flowArrow(THREE, sign, [lx, , lz]) {
  const length = lx / 2;
  const radius = length * 0.025;
  const material = new THREE.MeshLambertMaterial({ color: FLOW });
  const shaft = new THREE.Mesh(new THREE.CylinderBufferGeometry(radius, radius, length * 0.8, 12), material);
  shaft.position.y = length * 0.4;
  const head = new THREE.Mesh(new THREE.ConeBufferGeometry(radius * 3, length * 0.2, 16), material);
  head.position.y = length * 0.9;
  const arrow = new THREE.Group();
  arrow.add(shaft, head);
  arrow.rotation.z = -sign * (Math.PI / 2); // three.js's cylinders stand along y: lay it along x
  arrow.position.set(lx / 2 - (sign * length) / 2, 0, lz * 1.15);
  return arrow;
}

export class View3D {
  constructor(root) {
    this.root = root;
    this.canvas = root.querySelector("canvas");
    this.size = [this.canvas.width, this.canvas.height]; // CSS pixels; the renderer scales them
    this.status = root.querySelector(".view3d-status");
    this.key = root.querySelector(".view3d-key");
    this.caption = root.querySelector(".view3d-caption");
    this.controls = root.querySelector(".view3d-controls");
    this.player = new FramePlayer(
      root.querySelector(".view3d-play"),
      root.querySelector(".view3d-frame"),
      root.querySelector(".view3d-time"),
      (k) => this.showFrame(k),
      { play: "Play in 3D", pause: "Pause in 3D" },
    );
    this.camera3 = { ...HOME };
    this.runId = null;
    this.loading = null;
    for (const b of root.querySelectorAll("button[data-camera]")) {
      b.addEventListener("click", () => this.move(b.dataset.camera));
    }
    this.canvas.addEventListener("keydown", (e) => {
      const action = { ArrowLeft: "left", ArrowRight: "right", ArrowUp: "up", ArrowDown: "down", "+": "in", "=": "in", "-": "out", Home: "home" }[e.key];
      if (!action) return;
      e.preventDefault();
      this.move(action);
    });
    this.dragFrom = null;
    this.canvas.addEventListener("pointerdown", (e) => {
      this.dragFrom = [e.clientX, e.clientY];
      this.canvas.setPointerCapture(e.pointerId);
    });
    this.canvas.addEventListener("pointermove", (e) => {
      if (!this.dragFrom) return;
      const [x, y] = this.dragFrom;
      this.dragFrom = [e.clientX, e.clientY];
      this.camera3.azimuth -= (e.clientX - x) * 0.01;
      this.camera3.elevation = Math.min(1.5, Math.max(-1.5, this.camera3.elevation + (e.clientY - y) * 0.01));
      this.aim();
    });
    this.canvas.addEventListener("pointerup", () => (this.dragFrom = null));
    this.canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.move(e.deltaY < 0 ? "in" : "out");
    });
  }

  say(text) {
    this.status.textContent = text;
  }

  // Shows run `run` (loads three.js and the run's frames the first time).
  async open(run) {
    if (this.runId === run.id) return this.loading;
    this.runId = run.id;
    this.loading = this.load(run);
    return this.loading;
  }

  async load(run) {
    this.player.pause();
    this.controls.hidden = true;
    this.say("Loading the 3D view...");
    const { THREE, why } = await loadThree();
    if (!THREE) {
      this.canvas.hidden = true;
      this.say(
        "The 3D view needs the three.js library, which is not installed on this server " +
          "(Debian package libjs-three; scripts/setup.sh installs it). The preview above and " +
          `the ParaView downloads show the same frames. (${why})`,
      );
      return;
    }
    let data;
    try {
      data = await api.frames(run.id);
    } catch (e) {
      this.say(`No frames to show in 3D: ${e.message}.`);
      return;
    }
    if (this.runId !== run.id) return;
    try {
      this.build(THREE, data);
    } catch (e) {
      this.canvas.hidden = true;
      this.say(`This browser cannot draw the 3D view (WebGL is off or missing): ${e.message}`);
      return;
    }
    this.canvas.hidden = false;
    this.controls.hidden = false;
    this.say("");
    this.player.setTimes(data.time);
  }

  build(THREE, data) {
    const n = data.grains;
    this.THREE = THREE;
    this.position = floats(data.position);
    const diameter = Array.from(floats(data.diameter));
    const density = Array.from(floats(data.density));
    if (!this.renderer) {
      this.renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
      this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    }
    this.renderer.setSize(...this.size, false);
    this.scene?.traverse((o) => {
      o.geometry?.dispose();
      o.material?.dispose();
    });
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(BACKGROUND);
    this.scene = scene;
    const [lx, ly, lz] = data.box || [1, 1, 1];
    this.box = [lx, ly, lz];

    const outline = new THREE.LineSegments(
      new THREE.EdgesGeometry(new THREE.BoxBufferGeometry(lx, ly, lz)),
      new THREE.LineBasicMaterial({ color: 0x555555 }),
    );
    outline.position.set(lx / 2, ly / 2, lz / 2);
    scene.add(outline);
    if (data.bed && data.bed !== "none") {
      const bed = new THREE.Mesh(
        new THREE.PlaneBufferGeometry(lx, ly),
        new THREE.MeshLambertMaterial({ color: SAND, side: THREE.DoubleSide }),
      );
      bed.position.set(lx / 2, ly / 2, 0);
      scene.add(bed);
    }
    const flow = flowOf(data.flow);
    if (flow.sign) scene.add(flowArrow(THREE, flow.sign, this.box));

    // one sphere of unit diameter, scaled by each grain's own: true size
    const colours = grainColours({ ids: diameter, diameter, density }, 0);
    const byValue = colours && colours.label !== "grain number";
    const geometry = new THREE.SphereBufferGeometry(0.5, n > 2000 ? 10 : 16, n > 2000 ? 8 : 12);
    const rgb = new Float32Array(n * 3);
    const lo = byValue ? Math.min(...colours.values) : 0;
    const hi = byValue ? Math.max(...colours.values) : 1;
    const c = new THREE.Color();
    for (let i = 0; i < n; i++) {
      c.set(byValue ? viridis((colours.values[i] - lo) / (hi - lo)) : GRAIN);
      rgb.set([c.r, c.g, c.b], 3 * i);
    }
    // a per-instance colour: r111's InstancedMesh has none of its own, a divided attribute does it
    geometry.setAttribute("color", new THREE.InstancedBufferAttribute(rgb, 3));
    const material = new THREE.MeshLambertMaterial({ vertexColors: THREE.VertexColors });
    const grains = new THREE.InstancedMesh(geometry, material, n);
    grains.frustumCulled = false; // its bounds are the one sphere's, not the grains'
    this.grains = grains;
    this.diameter = diameter;
    scene.add(grains);

    scene.add(new THREE.AmbientLight(0xffffff, 0.55));
    const sun = new THREE.DirectionalLight(0xffffff, 0.6);
    sun.position.set(lx * 0.3, -ly, lz * 4);
    scene.add(sun);

    this.camera = new THREE.PerspectiveCamera(FOV, this.size[0] / this.size[1], 1e-6, 1e6);
    this.camera.up.set(0, 0, 1);
    this.radius = 0.5 * Math.hypot(lx, ly, lz * 1.2);
    this.camera3 = { ...HOME };
    this.aim();

    this.key.replaceChildren(byValue ? colourKey(colours.label, colours.values) : "");
    const sizes = byValue || diameter.length === 0 ? "" : `, all d = ${short(diameter[0])} m`;
    this.caption.textContent =
      `${n} grain(s) at true size${sizes} in the ${short(lx)} x ${short(ly)} x ${short(lz)} m box ` +
      `(outline)${data.bed && data.bed !== "none" ? `, the bed (${data.bed}) as the sand-coloured floor z = 0` : ""}; ` +
      `${flow.sign ? `the blue arrow above the front edge: ${flow.words}` : flow.words}` +
      `${byValue ? `; grains coloured by ${colours.label.replace(/ \(.*/, "")} on the bar below` : ""}. ` +
      `${data.time.length} of ${data.frames} stored frames.`;
  }

  // the camera on a sphere round the box's centre, far enough to hold the whole box
  aim() {
    if (!this.camera) return;
    const { azimuth, elevation, zoom } = this.camera3;
    const [lx, ly, lz] = this.box;
    const fit = this.radius / Math.sin(((FOV / 2) * Math.PI) / 180);
    const d = (fit * 0.8) / zoom; // a flat box fills its bounding sphere's picture loosely
    const cx = lx / 2;
    const cy = ly / 2;
    const cz = lz / 2;
    this.camera.position.set(
      cx + d * Math.cos(elevation) * Math.cos(azimuth),
      cy + d * Math.cos(elevation) * Math.sin(azimuth),
      cz + d * Math.sin(elevation),
    );
    this.camera.near = d / 100;
    this.camera.far = d * 10;
    this.camera.lookAt(cx, cy, cz);
    this.camera.updateProjectionMatrix();
    this.render();
  }

  move(action) {
    const v = this.camera3;
    if (action === "left") v.azimuth -= TURN;
    else if (action === "right") v.azimuth += TURN;
    else if (action === "up") v.elevation = Math.min(1.5, v.elevation + TURN);
    else if (action === "down") v.elevation = Math.max(-1.5, v.elevation - TURN);
    else if (action === "in") v.zoom = Math.min(20, v.zoom * 1.25);
    else if (action === "out") v.zoom = Math.max(0.2, v.zoom / 1.25);
    else if (action === "home") this.camera3 = { ...HOME };
    this.aim();
  }

  // frame k's positions into the instance matrices: scale d, then move to the grain's place
  showFrame(k) {
    if (!this.grains) return;
    const n = this.diameter.length;
    const m = this.grains.instanceMatrix.array;
    const p = this.position;
    const base = k * n * 3;
    for (let i = 0; i < n; i++) {
      const d = this.diameter[i];
      const o = 16 * i;
      m.fill(0, o, o + 16);
      m[o] = m[o + 5] = m[o + 10] = d;
      m[o + 12] = p[base + 3 * i];
      m[o + 13] = p[base + 3 * i + 1];
      m[o + 14] = p[base + 3 * i + 2];
      m[o + 15] = 1;
    }
    this.grains.instanceMatrix.needsUpdate = true;
    this.render();
  }

  render() {
    if (this.renderer && this.camera) this.renderer.render(this.scene, this.camera);
  }

  // for the browser tests: what the last picture took (draw calls, triangles), and the frame
  info() {
    const r = this.renderer?.info.render;
    return { calls: r?.calls ?? 0, triangles: r?.triangles ?? 0, frame: this.player.frame, grains: this.diameter?.length ?? 0 };
  }
}
