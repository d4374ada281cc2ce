// The player's controls: a bar (play/pause, scrub bar with time and frame, speed, loop, follow, LBS/DQS,
// skeleton and mesh toggles), a list of the files with an animation menu each, and a key help.
const CSS = `
.qt-root{position:relative;overflow:hidden;background:linear-gradient(#4d5766,#1a1c21);color:#e8eaed;
  font:13px/1.3 system-ui,-apple-system,"Segoe UI",sans-serif;outline:none;user-select:none;min-height:200px}
.qt-root canvas{display:block;width:100%;height:100%;touch-action:none}
.qt-bar{position:absolute;left:0;right:0;bottom:0;display:flex;gap:8px;align-items:center;padding:6px 10px;
  background:rgba(16,18,22,.72);flex-wrap:wrap}
.qt-bar button,.qt-bar select,.qt-list select{background:#2b3038;color:#e8eaed;border:1px solid #4a515c;
  border-radius:4px;padding:2px 7px;font:inherit;cursor:pointer}
.qt-bar button.qt-on{background:#3d6ea8;border-color:#5b8cc6}
.qt-bar input[type=range]{flex:1;min-width:120px;accent-color:#4c9be8}
.qt-time{font-variant-numeric:tabular-nums;min-width:150px;text-align:right}
.qt-grid{opacity:.7;font-size:12px}
.qt-list{position:absolute;left:8px;top:8px;display:flex;flex-direction:column;gap:4px;max-width:45%}
.qt-item{background:rgba(16,18,22,.6);border-radius:4px;padding:3px 7px;display:flex;gap:6px;align-items:center}
.qt-swatch{width:10px;height:10px;border-radius:2px;flex:none}
.qt-name{overflow:hidden;text-overflow:ellipsis;white-space:nowrap}
.qt-help{position:absolute;right:8px;top:8px;background:rgba(16,18,22,.85);border-radius:4px;padding:8px 10px;
  display:none;white-space:pre;font:12px/1.45 ui-monospace,monospace}
.qt-help.qt-shown{display:block}
.qt-msg{position:absolute;left:50%;top:45%;transform:translate(-50%,-50%);background:rgba(16,18,22,.85);
  padding:10px 14px;border-radius:6px;max-width:80%}
`;

export const KEYS = [
  ['Space', 'play / pause'],
  ['← →', 'one frame back / forward (Shift: 1 s)'],
  ['Home End', 'first / last frame'],
  ['[ ] - +', 'slower / faster'],
  ['L', 'loop on / off'],
  ['C', 'camera follows the first figure'],
  ['F R', 'frame the motion again (reset the camera)'],
  ['K', 'skeleton on / off'],
  ['M', 'mesh on / off'],
  ['X', 'skeleton in front of the mesh'],
  ['D', 'LBS / DQS skinning'],
  ['G', 'ground grid on / off'],
  ['1 … 9', 'animation of the first file'],
  ['H ?', 'this help'],
  ['mouse', 'left drag orbit, right drag pan, wheel zoom'],
];

export const SPEEDS = [0.1, 0.25, 0.5, 1, 1.5, 2, 4];

function el(tag, attrs = {}, parent = null) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'text') e.textContent = v;
    else if (k === 'class') e.className = v;
    else e.setAttribute(k, v);
  }
  if (parent) parent.appendChild(e);
  return e;
}

function injectStyle(doc) {
  if (doc.getElementById('quatrig-player-style')) return;
  const s = doc.createElement('style');
  s.id = 'quatrig-player-style';
  s.textContent = CSS;
  doc.head.appendChild(s);
}

export class Controls {
  constructor(root, player, showBar = true) {
    injectStyle(root.ownerDocument);
    this.player = player;
    this.root = root;
    const bar = el('div', { class: 'qt-bar' }, root);
    if (!showBar) bar.style.display = 'none';
    this.bar = bar;
    this.play = el('button', { class: 'qt-play', title: 'play / pause (Space)', text: '▶' }, bar);
    this.scrub = el('input', { class: 'qt-scrub', type: 'range', min: '0', max: '1', step: 'any', value: '0' }, bar);
    this.scrub.title = 'time (← → step a frame)';
    this.time = el('span', { class: 'qt-time', text: '' }, bar);
    this.speed = el('select', { class: 'qt-speed', title: 'speed ([ ])' }, bar);
    for (const s of SPEEDS) el('option', { value: String(s), text: `${s}×` }, this.speed);
    this.loop = el('button', { class: 'qt-loop', title: 'loop (L)', text: 'loop' }, bar);
    this.follow = el('button', { class: 'qt-follow', title: 'camera follows the first figure (C)', text: 'follow' }, bar);
    this.skinning = el('select', { class: 'qt-skinning', title: 'skinning (D)' }, bar);
    el('option', { value: 'lbs', text: 'LBS' }, this.skinning);
    el('option', { value: 'dqs', text: 'DQS' }, this.skinning);
    this.skeleton = el('button', { class: 'qt-skeleton', title: 'skeleton (K)', text: 'skeleton' }, bar);
    this.mesh = el('button', { class: 'qt-mesh', title: 'mesh (M)', text: 'mesh' }, bar);
    this.grid = el('span', { class: 'qt-grid', title: 'ground grid spacing (G hides the ground)' }, bar);
    this.helpButton = el('button', { class: 'qt-help-button', title: 'keys (H)', text: '?' }, bar);
    this.list = el('div', { class: 'qt-list' }, root);
    this.help = el('div', { class: 'qt-help' }, root);
    this.help.textContent = KEYS.map(([k, what]) => `${k.padEnd(9)} ${what}`).join('\n');
    this.menus = [];

    this.play.addEventListener('click', () => player.toggle());
    this.scrub.addEventListener('input', () => player.seek(Number(this.scrub.value)));
    this.speed.addEventListener('change', () => player.setSpeed(Number(this.speed.value)));
    this.loop.addEventListener('click', () => player.setLoop(!player.loop));
    this.follow.addEventListener('click', () => player.setFollow(!player.follow));
    this.skinning.addEventListener('change', () => player.setSkinning(this.skinning.value));
    this.skeleton.addEventListener('click', () => player.setSkeletonVisible(!player.showSkeleton));
    this.mesh.addEventListener('click', () => player.setMeshVisible(!player.showMesh));
    this.helpButton.addEventListener('click', () => this.toggleHelp());
    for (const b of [this.play, this.loop, this.follow, this.skeleton, this.mesh, this.helpButton]) {
      b.addEventListener('keydown', (e) => e.key === ' ' && e.preventDefault()); // Space plays, not clicks
    }
  }

  toggleHelp() {
    this.help.classList.toggle('qt-shown');
  }

  /** One row per file: colour, name, and an animation menu when it has several. */
  setItems(items) {
    this.list.replaceChildren();
    this.menus = [];
    items.forEach((item, i) => {
      const row = el('div', { class: 'qt-item' }, this.list);
      const sw = el('span', { class: 'qt-swatch' }, row);
      sw.style.background = item.color;
      el('span', { class: 'qt-name', text: item.name, title: item.name }, row);
      if (item.animations.length > 1) {
        const menu = el('select', { class: 'qt-clip', 'data-item': String(i), title: 'animation (1 … 9)' }, row);
        item.animations.forEach((a, k) => el('option', { value: String(k), text: a.name || `animation ${k}` }, menu));
        menu.addEventListener('change', () => this.player.setClip(Number(menu.value), i));
        this.menus.push(menu);
      } else {
        this.menus.push(null);
      }
    });
    this.skinning.style.display = items.some((it) => it.skinned) ? '' : 'none';
    this.mesh.style.display = items.some((it) => it.hasMesh) ? '' : 'none';
  }

  /** The minor grid spacing, in glTF's metres: "grid 0.2 m", "grid 5 cm". */
  setGrid(spacing) {
    let text = `${Number(spacing.toPrecision(3))} m`;
    if (spacing < 0.01) text = `${Number((spacing * 1000).toPrecision(3))} mm`;
    else if (spacing < 1) text = `${Number((spacing * 100).toPrecision(3))} cm`;
    this.grid.textContent = `grid ${text}`;
  }

  message(text) {
    const m = el('div', { class: 'qt-msg', text }, this.root);
    return m;
  }

  /** Show the player's state. */
  sync(p) {
    this.play.textContent = p.playing ? '❚❚' : '▶';
    this.scrub.max = String(Math.max(p.duration, 1e-6));
    if (document.activeElement !== this.scrub || !p.playing) this.scrub.value = String(p.time);
    const fps = p.fps;
    const frame = Math.round(p.time * fps);
    const frames = Math.round(p.duration * fps);
    this.time.textContent = `${p.time.toFixed(2)} / ${p.duration.toFixed(2)} s · ${frame}/${frames}`;
    this.speed.value = String(SPEEDS.includes(p.speed) ? p.speed : 1);
    this.loop.classList.toggle('qt-on', p.loop);
    this.follow.classList.toggle('qt-on', p.follow);
    this.skinning.value = p.skinning;
    this.skeleton.classList.toggle('qt-on', p.showSkeleton);
    this.mesh.classList.toggle('qt-on', p.showMesh);
    p.items.forEach((it, i) => {
      if (this.menus[i]) this.menus[i].value = String(it.clip);
    });
  }
}
