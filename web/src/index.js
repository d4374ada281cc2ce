// quatrig player entry point.  One ES module serves three hosts:
// - the page `quatrig serve` sends and the file `quatrig export-html` writes: a <script type="module"> finds
//   <script type="application/json" id="quatrig-config"> and boots a player filling #quatrig-player;
// - Jupyter: anywidget imports this module and calls the default export's render({model, el});
// - anyone: `import { mount } from './player.js'`.
import { Player } from './player.js';

export { Player };
export { dqsMaterial, DQS_GLSL } from './dqs.js';
export const THREE_VERSION = __THREE_VERSION__;

function register(p) {
  window.quatrigPlayers = window.quatrigPlayers || [];
  window.quatrigPlayers.push(p);
  window.quatrigPlayer = p;
  return p;
}

/** Create a player in `el` and load `sources` (or config.items): [{data, name, joints, …}]. */
export function mount(el, config = {}, sources = null) {
  const p = register(new Player(el, config));
  p.load(sources ?? config.items ?? []);
  return p;
}

/** Settings from the page address: ?t=1.5&paused&speed=0.5&clip=Run&skinning=dqs&ui=0&aa=0&camera=x,y,z,d,yaw,pitch,fov */
function fromQuery(config, search) {
  const q = new URLSearchParams(search);
  const state = { ...(config.state ?? {}) };
  if (q.has('t')) state.time = Number(q.get('t'));
  if (q.has('paused')) state.playing = false;
  if (q.has('speed')) state.speed = Number(q.get('speed'));
  if (q.has('loop')) state.loop = q.get('loop') !== '0';
  if (q.has('follow')) state.follow = q.get('follow') !== '0';
  if (q.has('skinning')) state.skinning = q.get('skinning');
  if (q.has('clip')) state.clip = q.get('clip');
  if (q.has('skeleton')) state.skeleton = q.get('skeleton') !== '0';
  if (q.has('mesh')) state.mesh = q.get('mesh') !== '0';
  const out = { ...config, state };
  if (q.has('ui')) out.ui = q.get('ui') !== '0';
  if (q.has('aa')) out.antialias = q.get('aa') !== '0';
  if (q.has('camera')) {
    const v = q.get('camera').split(',').map(Number);
    if (v.length >= 6 && v.every(Number.isFinite)) {
      out.camera = { target: v.slice(0, 3), distance: v[3], yaw: v[4], pitch: v[5] };
      if (v.length >= 7) out.camera.fov = v[6];
    }
  }
  return out;
}

async function bytesOf(item) {
  if (item.data) return item.data;
  if (item.dataElement) return document.getElementById(item.dataElement).textContent.trim();
  const r = await fetch(item.url);
  if (!r.ok) throw new Error(`${item.url}: HTTP ${r.status}`);
  return r.arrayBuffer();
}

/** A Player, or null after writing why there is none (no WebGL 2 in this browser) into `root`. */
function create(root, config) {
  try {
    return register(new Player(root, config));
  } catch (err) {
    const msg = document.createElement('div');
    msg.style.cssText = 'padding:1em;font:14px system-ui,sans-serif;color:#e8eaed;background:#1a1c21';
    msg.textContent =
      'quatrig: this browser cannot draw the player (it needs WebGL 2; check that hardware acceleration ' +
      `or WebGL is enabled): ${err?.message ?? err}`;
    root.replaceChildren(msg);
    window.quatrigPlayer = { isReady: false, error: msg.textContent };
    return null;
  }
}

async function bootPage() {
  const node = document.getElementById('quatrig-config');
  const root = document.getElementById('quatrig-player');
  if (!node || !root) return;
  const config = fromQuery(JSON.parse(node.textContent), window.location.search);
  const p = create(root, config);
  if (!p) return;
  window.addEventListener('keydown', (e) => {
    if (e.target === document.body || e.target === document.documentElement) p.key(e);
  });
  root.focus();
  try {
    const sources = await Promise.all(config.items.map(async (it) => ({ ...it, data: await bytesOf(it) })));
    await p.load(sources);
    if (config.state?.clip !== undefined && config.state.clip !== null) p.setClip(config.state.clip);
    if (config.state?.time) p.seek(config.state.time);
  } catch (err) {
    p.error = String(err?.message ?? err);
    p.ui.message(`quatrig: cannot load the motion: ${p.error}`);
    console.error('quatrig player:', err);
  }
}

if (typeof document !== 'undefined') {
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', bootPage);
  else bootPage();
}

// ---------------------------------------------------------------------- anywidget
function render({ model, el }) {
  const root = document.createElement('div');
  root.style.width = '100%';
  root.style.height = `${model.get('height') || 420}px`;
  // keys pressed in the player are the player's, not JupyterLab's (D D would delete the cell)
  root.setAttribute('data-lm-suppress-shortcuts', 'true');
  root.setAttribute('data-p-suppress-shortcuts', 'true');
  el.appendChild(root);
  const config = model.get('_config') || {};
  const state = {
    ...(config.state ?? {}),
    time: model.get('time'),
    playing: model.get('playing'),
    speed: model.get('speed'),
  };
  const p = create(root, { ...config, state });
  if (!p) return () => {};
  const datas = [model.get('glb'), ...(model.get('more_glbs') || [])];
  const sources = (config.items ?? []).map((it, i) => ({ ...it, data: datas[i] }));
  let lastSent = 0;
  const send = (force) => {
    const now = performance.now();
    if (!force && now - lastSent < 250) return;
    lastSent = now;
    model.set('time', p.time);
    model.set('playing', p.playing);
    model.save_changes();
  };
  p.onChange((kind) => {
    if (!p.isReady) return;
    if (kind === 'tick') send(false);
    else if (kind === 'time' || kind === 'playing') send(true);
    else if (kind === 'speed') {
      model.set('speed', p.speed);
      model.save_changes();
    } else if (kind === 'clip') {
      const it = p.items[0];
      const cur = model.get('clip');
      const v = typeof cur === 'string' ? it.animations[it.clip].name : it.clip;
      if (v !== cur) {
        model.set('clip', v);
        model.save_changes();
      }
    }
  });
  const onTime = () => {
    const t = Number(model.get('time'));
    if (Math.abs(t - p.time) > 1e-9) p.seek(t);
  };
  const onPlaying = () => (model.get('playing') ? p.play() : p.pause());
  const onSpeed = () => p.setSpeed(model.get('speed'));
  const onClip = () => p.setClip(model.get('clip'));
  model.on('change:time', onTime);
  model.on('change:playing', onPlaying);
  model.on('change:speed', onSpeed);
  model.on('change:clip', onClip);
  p.load(sources).then(() => {
    const c = model.get('clip');
    if (c !== 0 && c !== null && c !== '') p.setClip(c);
    onTime();
  });
  return () => {
    model.off('change:time', onTime);
    model.off('change:playing', onPlaying);
    model.off('change:speed', onSpeed);
    model.off('change:clip', onClip);
    p.dispose();
    const list = window.quatrigPlayers || [];
    const k = list.indexOf(p);
    if (k >= 0) list.splice(k, 1);
  };
}

export default { render };
