// Soft contact shadows, after quatrig's renderer: every joint and bone middle casts a soft dark disc on the
// ground straight below it, weighed by exp(-h / (0.35 · size)) (parts high above the ground cast next to
// nothing) and wider the higher it is.  One instanced mesh for all figures.
import {
  CircleGeometry,
  DynamicDrawUsage,
  InstancedBufferAttribute,
  InstancedMesh,
  Matrix4,
  ShaderMaterial,
} from 'three';

const VS = /* glsl */ `
attribute float aAlpha;
varying vec2 vUv;
varying float vAlpha;
void main() {
  vUv = uv;
  vAlpha = aAlpha;
  gl_Position = projectionMatrix * viewMatrix * modelMatrix * instanceMatrix * vec4(position, 1.0);
}
`;

const FS = /* glsl */ `
varying vec2 vUv;
varying float vAlpha;
void main() {
  float r = length(vUv - 0.5) * 2.0;
  float a = vAlpha * (1.0 - smoothstep(0.0, 1.0, r));
  gl_FragColor = vec4(0.0, 0.0, 0.0, a * a * (3.0 - 2.0 * a));
}
`;

export class ContactShadows {
  /** @param {{overlay: SkeletonOverlay, size: number}[]} items  @param {number} groundY */
  constructor(items, groundY) {
    this.items = items;
    this.groundY = groundY;
    let n = 0;
    for (const it of items) n += it.overlay.joints.length + it.overlay.bones.length;
    this.mesh = new InstancedMesh(
      new CircleGeometry(1, 24).rotateX(-Math.PI / 2),
      new ShaderMaterial({ vertexShader: VS, fragmentShader: FS, transparent: true, depthWrite: false }),
      Math.max(n, 1),
    );
    this.alpha = new InstancedBufferAttribute(new Float32Array(Math.max(n, 1)), 1);
    this.alpha.setUsage(DynamicDrawUsage);
    this.mesh.geometry.setAttribute('aAlpha', this.alpha);
    this.mesh.instanceMatrix.setUsage(DynamicDrawUsage);
    this.mesh.frustumCulled = false;
    this.mesh.renderOrder = -0.5; // after the ground, before the figures
    this.mesh.name = 'quatrig-contact-shadows';
    this.mesh.count = 0;
    this._m = new Matrix4();
  }

  _cast(k, x, y, z, size, radius) {
    const h = Math.max(y - this.groundY, 0);
    const alpha = 0.6 * Math.exp(-h / (0.35 * size));
    if (alpha < 0.01) return k;
    const r = radius + 0.3 * h;
    this._m.set(r, 0, 0, x, 0, 1, 0, this.groundY + 1e-4 * size, 0, 0, r, z, 0, 0, 0, 1);
    this.mesh.setMatrixAt(k, this._m);
    this.alpha.array[k] = alpha / (1 + h / (0.3 * size)); // spread thinner as it widens
    return k + 1;
  }

  /** Re-cast from the overlays' current joint positions (call after they update). */
  update() {
    let k = 0;
    for (const it of this.items) {
      const o = it.overlay;
      const s = o.size;
      for (let j = 0; j < o.positions.length; j++) {
        if (o.hidden[j]) continue;
        const p = o.positions[j];
        k = this._cast(k, p.x, p.y, p.z, s, 0.06 * s);
      }
      for (const [a, b] of o.bones) {
        const p = o.positions[a];
        const q = o.positions[b];
        k = this._cast(k, (p.x + q.x) / 2, (p.y + q.y) / 2, (p.z + q.z) / 2, s, 0.06 * s);
      }
    }
    this.mesh.count = k;
    this.mesh.instanceMatrix.needsUpdate = true;
    this.alpha.needsUpdate = true;
  }
}
