// The quatrig player: loads glb files (written by quatrig, or any glTF 2.0 binary) into one three.js scene,
// side by side, and plays them with one clock.  Playback state (time, speed, loop, …) lives here, never in
// the motion (as in quatrig: data apart from playback state).
import {
  AmbientLight,
  AnimationMixer,
  DirectionalLight,
  Group,
  HemisphereLight,
  LoopOnce,
  Object3D,
  PerspectiveCamera,
  Scene,
  Vector3,
  WebGLRenderer,
} from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { applyOrbit, frameBox, orbitOf } from './camera.js';
import { dqsMaterial } from './dqs.js';
import { groundMesh } from './ground.js';
import { ContactShadows } from './shadows.js';
import { SkeletonOverlay } from './skeleton.js';
import { Controls, SPEEDS } from './ui.js';

const PALETTE = ['#4c9be8', '#f28e2b', '#59c26b', '#e15759', '#b07aa1', '#76b7b2', '#edc948', '#ff9da7', '#9c755f'];
const DEFAULT_VIEW = { yaw: (28 * Math.PI) / 180, pitch: (14 * Math.PI) / 180, fov: (35 * Math.PI) / 180 };

/** ArrayBuffer of a base64 string, ArrayBuffer, DataView or typed array. */
export function toArrayBuffer(data) {
  if (data instanceof ArrayBuffer) return data;
  if (ArrayBuffer.isView(data)) return data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  if (typeof data === 'string') {
    const s = atob(data);
    const b = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
    return b.buffer;
  }
  throw new Error(`cannot read motion data of type ${Object.prototype.toString.call(data)}`);
}

/** quatrig's Scene.grid_spacing: a 1-2-5 number near a fifth of the figure size. */
export function gridSpacing(size) {
  const s = size / 5;
  const e = 10 ** Math.floor(Math.log10(s));
  for (const m of [1, 2, 5, 10]) if (m * e >= s * 0.7) return m * e;
  return 10 * e;
}

export class Player {
  constructor(root, config = {}) {
    this.root = root;
    this.config = config;
    root.classList.add('qt-root');
    if (!root.hasAttribute('tabindex')) root.tabIndex = 0;
    this.renderer = new WebGLRenderer({
      antialias: config.antialias !== false,
      alpha: true,
      preserveDrawingBuffer: Boolean(config.preserveDrawingBuffer),
    });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0x000000, 0);
    this.canvas = this.renderer.domElement;
    root.appendChild(this.canvas);
    this.scene = new Scene();
    this.camera = new PerspectiveCamera(35, 16 / 9, 0.01, 1000);
    this.scene.add(this.camera);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.enableDamping = false;
    this.controls.addEventListener('change', () => {
      this.dirty = true;
      this.cameraMoves += 1;
    });
    this.cameraMoves = 0;
    this.userMovedCamera = false; // until then, a resize frames the motion again for the new shape
    this.controls.addEventListener('start', () => {
      this.userMovedCamera = true;
    });
    this.scene.add(new HemisphereLight(0xdfe8ff, 0x30343a, 1.6));
    this.scene.add(new AmbientLight(0xffffff, 0.25));
    const key = new DirectionalLight(0xffffff, 2.2);
    key.position.set(-0.6, 0.8, 0.45); // quatrig's head light: from the viewer's left, above, behind
    const aim = new Object3D();
    this.camera.add(key, aim);
    key.target = aim;
    this.ground = new Group();
    this.ground.name = 'quatrig-ground';
    this.scene.add(this.ground);

    const s = config.state ?? {};
    this.time = Number(s.time ?? 0);
    this.playing = s.playing ?? true;
    this.speed = Number(s.speed ?? 1);
    this.loop = s.loop ?? true;
    this.follow = Boolean(s.follow ?? false);
    this.skinning = s.skinning === 'dqs' ? 'dqs' : 'lbs';
    this.showSkeleton = s.skeleton ?? true;
    this.showMesh = s.mesh ?? true;
    this.xray = Boolean(s.xray ?? false);
    this.items = [];
    this.dirty = true;
    this.frames = 0;
    this.listeners = [];
    this.created = performance.now();
    this.firstFrameAt = null;
    this.isReady = false;
    this.error = null;
    this._followFrom = null;
    this._raf = null;
    this._last = null;
    this.ui = new Controls(root, this, config.ui !== false);
    this._onKey = (e) => this.key(e);
    root.addEventListener('keydown', this._onKey);
    this._resize = new ResizeObserver(() => this.resize());
    this._resize.observe(root);
    // off screen (a notebook scrolled past the widget): the clock runs, nothing is drawn
    this.visible = true;
    this._seen = new IntersectionObserver((entries) => {
      this.visible = entries[entries.length - 1].isIntersecting;
      this.dirty = true;
    });
    this._seen.observe(root);
    this.resize();
    this.ready = new Promise((resolve, reject) => {
      this._resolveReady = resolve;
      this._rejectReady = reject;
    });
    this.ready.catch(() => {}); // a failed load is reported on the page and in .error
  }

  // ------------------------------------------------------------------ loading
  /**
   * Load the motions: each {data: ArrayBuffer|base64|DataView, name, color, offset, joints (node index per
   * joint), parents, hidden, endSites, size, fps, animations}.  Resolves when the first frame is drawn.
   */
  async load(sources) {
    try {
      const loader = new GLTFLoader();
      const parsed = await Promise.all(sources.map((src) => loader.parseAsync(toArrayBuffer(src.data), '')));
      parsed.forEach((gltf, i) => this.addItem(gltf, sources[i], i));
      this.fitGround();
      this.resetCamera();
      this.applyTime();
      this.applySkinning();
      this.applyVisibility();
      this.ui.setItems(this.items.map((it) => this.describe(it)));
      this.start();
      await new Promise((r) => requestAnimationFrame(() => r()));
      this.renderNow();
      this.isReady = true;
      this.root.dataset.quatrigReady = '1';
      this._resolveReady(this);
    } catch (err) {
      this.error = String(err?.message ?? err);
      this.ui.message(`quatrig: cannot show this motion: ${this.error}`);
      console.error('quatrig player:', err);
      this._rejectReady(err);
    }
    return this;
  }

  addItem(gltf, src, index) {
    const wrapper = new Group();
    wrapper.name = src.name ?? `motion ${index}`;
    const off = src.offset ?? [0, 0, 0];
    wrapper.position.set(off[0], off[1], off[2]);
    wrapper.scale.setScalar(Number(src.scale) > 0 ? Number(src.scale) : 1); // Scene's match_sizes (units)
    const scene = gltf.scene ?? gltf.scenes[0];
    wrapper.add(scene);
    this.scene.add(wrapper);
    wrapper.updateMatrixWorld(true);
    // glTF node index → object
    const byNode = new Map();
    scene.traverse((o) => {
      const a = gltf.parser.associations.get(o);
      if (a && a.nodes !== undefined && !byNode.has(a.nodes)) byNode.set(a.nodes, o);
    });
    let joints;
    if (Array.isArray(src.joints) && src.joints.every((n) => byNode.has(n))) {
      joints = src.joints.map((n) => byNode.get(n));
    } else {
      const set = new Set();
      scene.traverse((o) => o.isSkinnedMesh && o.skeleton.bones.forEach((b) => set.add(b)));
      if (set.size === 0) scene.traverse((o) => o !== scene && !o.isMesh && set.add(o));
      joints = [...set];
    }
    const parents =
      src.parents ??
      joints.map((j) => {
        for (let p = j.parent; p; p = p.parent) {
          const k = joints.indexOf(p);
          if (k >= 0) return k;
        }
        return -1;
      });
    const skinned = [];
    const meshes = [];
    scene.traverse((o) => {
      if (o.isMesh) {
        meshes.push(o);
        o.frustumCulled = false; // skinned vertices move far from the bind-pose bounds
      }
      if (o.isSkinnedMesh) skinned.push(o);
    });
    let size = Number(src.size);
    if (!(size > 0)) {
      const p = joints.map((j) => j.getWorldPosition(new Vector3()));
      const lo = p.reduce((a, v) => a.min(v), p[0].clone());
      const hi = p.reduce((a, v) => a.max(v), p[0].clone());
      size = Math.max(hi.x - lo.x, hi.y - lo.y, hi.z - lo.z, 1e-3);
    }
    const color = src.color ?? PALETTE[index % PALETTE.length];
    const overlay = new SkeletonOverlay(joints, {
      parents,
      hidden: src.hidden,
      endSites: src.endSites,
      size,
      color,
    });
    for (const o of overlay.objects) this.scene.add(o);
    const mixer = gltf.animations.length ? new AnimationMixer(scene) : null;
    const actions = gltf.animations.map((clip) => {
      const a = mixer.clipAction(clip);
      a.setLoop(LoopOnce, 1);
      a.clampWhenFinished = true;
      return a;
    });
    const names = src.animations ?? gltf.animations.map((a) => a.name);
    const item = {
      index,
      name: src.name ?? wrapper.name,
      color,
      gltf,
      wrapper,
      joints,
      parents,
      hidden: src.hidden ?? joints.map(() => false),
      overlay,
      mixer,
      actions,
      animations: gltf.animations.map((a, k) => ({ name: names[k] ?? a.name, duration: a.duration })),
      clip: 0,
      skinned,
      meshes,
      size,
      fps: Number(src.fps) > 0 ? Number(src.fps) : 30,
      bounds: src.bounds ?? null,
    };
    if (actions.length) actions[0].play();
    this.items.push(item);
    return item;
  }

  describe(it) {
    return {
      name: it.name,
      color: it.color,
      animations: it.animations,
      skinned: it.skinned.length > 0,
      hasMesh: it.meshes.length > 0,
    };
  }

  // ------------------------------------------------------------------ ground and camera
  /** Bounds (lo, hi) of the figures over their motion: from quatrig when given, else of the first pose. */
  bounds() {
    if (this.config.bounds) return this.config.bounds;
    const lo = new Vector3(Infinity, Infinity, Infinity);
    const hi = new Vector3(-Infinity, -Infinity, -Infinity);
    for (const it of this.items) {
      if (it.bounds) {
        lo.min(new Vector3(...it.bounds[0]));
        hi.max(new Vector3(...it.bounds[1]));
        continue;
      }
      it.overlay.read();
      it.overlay.positions.forEach((p, j) => {
        if (!it.hidden[j]) {
          lo.min(p);
          hi.max(p);
        }
      });
    }
    if (!Number.isFinite(lo.x)) return [[-1, 0, -1], [1, 2, 1]];
    return [lo.toArray(), hi.toArray()];
  }

  fitGround() {
    this.ground.clear();
    const size = Math.max(...this.items.map((it) => it.size), 1e-3);
    const [lo, hi] = this.bounds();
    const g = this.config.ground ?? {
      y: lo[1],
      centre: [(lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2],
      half: Math.max(Math.max(hi[0] - lo[0], hi[2] - lo[2]) * 0.9, 2.5 * size),
      spacing: gridSpacing(size),
    };
    this.ground.add(groundMesh(g));
    this.shadows = new ContactShadows(this.items, g.y);
    this.ground.add(this.shadows.mesh);
    this.groundInfo = { ...g };
    this.ui.setGrid(g.spacing);
    this.dirty = true;
  }

  aspect() {
    const w = this.canvas.clientWidth || this.root.clientWidth || 1;
    const h = this.canvas.clientHeight || this.root.clientHeight || 1;
    return w / h;
  }

  /** The orbit camera of the config (exactly), or one framing the motion from quatrig's default angles. */
  resetCamera() {
    const c = this.config.camera;
    let orbit;
    if (c && c.target && c.distance) {
      orbit = { ...DEFAULT_VIEW, ...c };
    } else {
      const view = { ...DEFAULT_VIEW, margin: 1.02, ...(c ?? {}) };
      const [lo, hi] = this.bounds();
      orbit = frameBox(lo, hi, view, this.aspect());
    }
    applyOrbit(this.camera, this.controls, orbit, this.aspect());
    this._followFrom = null;
    this.dirty = true;
  }

  setCamera(orbit) {
    applyOrbit(this.camera, this.controls, { ...orbitOf(this.camera, this.controls), ...orbit }, this.aspect());
    this.dirty = true;
    this.renderNow();
  }

  cameraState() {
    return orbitOf(this.camera, this.controls);
  }

  resize() {
    const w = Math.max(1, this.root.clientWidth);
    const h = Math.max(1, this.root.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    if (this.isReady && !this.userMovedCamera && !this.follow) this.resetCamera();
    this.dirty = true;
  }

  // ------------------------------------------------------------------ playback
  get duration() {
    let d = 0;
    for (const it of this.items) if (it.actions.length) d = Math.max(d, it.animations[it.clip].duration);
    return d;
  }

  get fps() {
    return this.items.length ? this.items[0].fps : 30;
  }

  applyTime() {
    for (const it of this.items) {
      if (!it.mixer) continue;
      const d = it.animations[it.clip].duration;
      let t = this.time;
      if (this.loop && d > 0 && t > d) t = t % d;
      t = Math.min(Math.max(t, 0), d);
      const a = it.actions[it.clip];
      a.time = t;
      it.mixer.update(0);
    }
    this.scene.updateMatrixWorld(true);
    for (const it of this.items) it.overlay.update();
    this.shadows?.update();
    if (this.follow) this.followStep();
    this.dirty = true;
  }

  followStep() {
    const it = this.items[0];
    if (!it) return;
    let j = it.parents.findIndex((p, k) => p < 0 && !it.hidden[k]);
    if (j < 0) j = Math.max(0, it.hidden.indexOf(false));
    const p = it.overlay.positions[j];
    if (this._followFrom) {
      const dx = p.x - this._followFrom.x;
      const dz = p.z - this._followFrom.z;
      this.camera.position.x += dx;
      this.camera.position.z += dz;
      this.controls.target.x += dx;
      this.controls.target.z += dz;
      this.controls.update();
    }
    this._followFrom = p.clone();
  }

  emit(kind) {
    for (const f of this.listeners) f(kind, this);
  }

  onChange(f) {
    this.listeners.push(f);
  }

  seek(t) {
    const d = this.duration;
    this.time = Math.min(Math.max(Number(t) || 0, 0), d);
    this.applyTime();
    this.renderNow();
    this.emit('time');
  }

  step(frames) {
    const f = Math.round(this.time * this.fps) + frames;
    this.seek(f / this.fps);
  }

  play() {
    if (!this.loop && this.time >= this.duration) this.time = 0;
    this.playing = true;
    this._last = null;
    this.emit('playing');
  }

  pause() {
    this.playing = false;
    this.dirty = true;
    this.emit('playing');
    this.emit('time');
  }

  toggle() {
    if (this.playing) this.pause();
    else this.play();
  }

  setSpeed(s) {
    const v = Number(s);
    if (Number.isFinite(v) && v > 0) this.speed = v;
    this.dirty = true;
    this.emit('speed');
  }

  setLoop(on) {
    this.loop = Boolean(on);
    this.applyTime();
    this.emit('loop');
  }

  setFollow(on) {
    this.follow = Boolean(on);
    this._followFrom = null;
    if (this.follow) this.followStep();
    this.dirty = true;
    this.emit('follow');
  }

  /** Choose the animation (index or name) of one file, or of every file (item omitted) that has it. */
  setClip(which, item = null) {
    const targets = item === null ? this.items : [this.items[item]].filter(Boolean);
    for (const it of targets) {
      let k = typeof which === 'number' ? which : it.animations.findIndex((a) => a.name === which);
      if (typeof which === 'string' && k < 0 && /^\d+$/.test(which)) k = Number(which);
      if (!(k >= 0 && k < it.actions.length) || k === it.clip) continue;
      it.actions[it.clip].stop();
      it.clip = k;
      it.actions[k].reset().play();
    }
    this.time = Math.min(this.time, this.duration);
    this.applyTime();
    this.renderNow();
    this.emit('clip');
  }

  setSkinning(mode) {
    this.skinning = mode === 'dqs' ? 'dqs' : 'lbs';
    this.applySkinning();
    this.renderNow();
    this.emit('skinning');
  }

  applySkinning() {
    for (const it of this.items) {
      for (const m of it.skinned) {
        if (!m.userData.lbsMaterial) m.userData.lbsMaterial = m.material;
        if (this.skinning === 'dqs' && !m.userData.dqsMaterial) {
          const lbs = m.userData.lbsMaterial;
          m.userData.dqsMaterial = Array.isArray(lbs) ? lbs.map(dqsMaterial) : dqsMaterial(lbs);
        }
        m.material = this.skinning === 'dqs' ? m.userData.dqsMaterial : m.userData.lbsMaterial;
      }
    }
    this.dirty = true;
  }

  setSkeletonVisible(v) {
    this.showSkeleton = Boolean(v);
    this.applyVisibility();
  }

  setMeshVisible(v) {
    this.showMesh = Boolean(v);
    this.applyVisibility();
  }

  setXray(v) {
    this.xray = Boolean(v);
    this.applyVisibility();
  }

  applyVisibility() {
    for (const it of this.items) {
      for (const m of it.meshes) m.visible = this.showMesh;
      it.overlay.setVisible(this.showSkeleton);
      it.overlay.setInFront(this.xray && this.showMesh && it.meshes.length > 0);
    }
    this.dirty = true;
    this.renderNow();
  }

  key(e) {
    if (e.target && ['INPUT', 'SELECT', 'TEXTAREA'].includes(e.target.tagName) && e.key !== ' ') return;
    const k = e.key;
    const fps = this.fps;
    let used = true;
    if (k === ' ') this.toggle();
    else if (k === 'ArrowRight') e.shiftKey ? this.seek(this.time + 1) : this.step(1);
    else if (k === 'ArrowLeft') e.shiftKey ? this.seek(this.time - 1) : this.step(-1);
    else if (k === 'Home') this.seek(0);
    else if (k === 'End') this.seek(Math.floor(this.duration * fps + 1e-6) / fps);
    else if (['[', ']', '-', '+', '='].includes(k)) {
      const i = SPEEDS.indexOf(this.speed);
      const up = k === ']' || k === '+' || k === '=';
      const j = Math.min(SPEEDS.length - 1, Math.max(0, (i < 0 ? SPEEDS.indexOf(1) : i) + (up ? 1 : -1)));
      this.setSpeed(SPEEDS[j]);
    } else if (k === 'l' || k === 'L') this.setLoop(!this.loop);
    else if (k === 'c' || k === 'C') this.setFollow(!this.follow);
    else if (k === 'f' || k === 'F' || k === 'r' || k === 'R') this.resetCamera();
    else if (k === 'k' || k === 'K') this.setSkeletonVisible(!this.showSkeleton);
    else if (k === 'm' || k === 'M') this.setMeshVisible(!this.showMesh);
    else if (k === 'x' || k === 'X') this.setXray(!this.xray);
    else if (k === 'd' || k === 'D') this.setSkinning(this.skinning === 'dqs' ? 'lbs' : 'dqs');
    else if (k === 'g' || k === 'G') {
      this.ground.visible = !this.ground.visible;
      this.dirty = true;
    } else if (k === 'h' || k === 'H' || k === '?') this.ui.toggleHelp();
    else if (/^[1-9]$/.test(k)) this.setClip(Number(k) - 1, 0);
    else used = false;
    if (used) {
      e.preventDefault();
      e.stopPropagation();
      this.dirty = true;
    }
  }

  // ------------------------------------------------------------------ the frame loop
  start() {
    const tick = (now) => {
      this._raf = requestAnimationFrame(tick);
      this.tick(now);
    };
    this._raf = requestAnimationFrame(tick);
  }

  tick(now) {
    const dt = this._last === null ? 0 : Math.min((now - this._last) / 1000, 0.25);
    this._last = now;
    if (this.playing && this.items.length) {
      const d = this.duration;
      let t = this.time + dt * this.speed;
      if (t > d) {
        if (this.loop && d > 0) t %= d;
        else {
          t = d;
          this.playing = false;
          this.emit('playing');
        }
      }
      this.time = t;
      this.applyTime();
      this.emit('tick');
    }
    if (this.dirty && this.visible) this.renderNow();
  }

  renderNow() {
    this.renderer.render(this.scene, this.camera);
    this.frames += 1;
    if (this.firstFrameAt === null && this.items.length) this.firstFrameAt = performance.now();
    this.dirty = false;
    this.ui.sync(this);
  }

  /** PNG data URL of a freshly drawn frame. */
  capture() {
    this.renderNow();
    return this.canvas.toDataURL('image/png');
  }

  // ------------------------------------------------------------------ read-back for tests and tools
  state() {
    return {
      ready: this.isReady,
      error: this.error,
      time: this.time,
      duration: this.duration,
      fps: this.fps,
      frame: Math.round(this.time * this.fps),
      playing: this.playing,
      speed: this.speed,
      loop: this.loop,
      follow: this.follow,
      skinning: this.skinning,
      skeleton: this.showSkeleton,
      mesh: this.showMesh,
      frames: this.frames,
      camera: this.cameraState(),
      cameraMoves: this.cameraMoves,
      ground: this.groundInfo,
      items: this.items.map((it) => ({
        name: it.name,
        clip: it.clip,
        animation: it.animations[it.clip]?.name ?? null,
        animations: it.animations.map((a) => a.name),
        joints: it.joints.length,
        skinned: it.skinned.length,
        meshes: it.meshes.length,
        textured: it.meshes.filter((m) => [m.material].flat().some((x) => x && x.map)).length,
        size: it.size,
      })),
      canvas: [this.canvas.clientWidth, this.canvas.clientHeight],
    };
  }

  /** World positions (J, 3) of one file's joints, in quatrig's skeleton order. */
  jointWorldPositions(item = 0) {
    const it = this.items[item];
    this.scene.updateMatrixWorld(true);
    it.overlay.read();
    return it.overlay.positions.map((p) => [p.x, p.y, p.z]);
  }

  /** Pixel positions (J, 2) of one file's joints on the canvas: x right, y down, CSS pixels. */
  jointScreenPositions(item = 0) {
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    this.camera.updateMatrixWorld(true);
    return this.jointWorldPositions(item).map((p) => {
      const v = new Vector3(...p).project(this.camera);
      return [((v.x + 1) / 2) * w, ((1 - v.y) / 2) * h];
    });
  }

  dispose() {
    if (this._raf) cancelAnimationFrame(this._raf);
    this._resize.disconnect();
    this._seen.disconnect();
    this.root.removeEventListener('keydown', this._onKey);
    this.controls.dispose();
    for (const it of this.items) it.overlay.dispose();
    this.renderer.dispose();
    this.renderer.forceContextLoss?.();
  }
}
