// The skeleton overlay, drawn as quatrig's renderer draws it (src/quatrig/render/scene.py and meshes.py):
// Blender-style octahedral bones (waist at 10 % of the length, half-width 0.1·length kept between 1.6 % and
// 2.8 % of the figure size) in the character's colour, joint spheres (radius 1.6 % of the size, roots ×1.4)
// in that colour lightened by 35 %; end sites get no sphere, reference joints (hidden) neither bone nor sphere.
import {
  BufferGeometry,
  Color,
  DynamicDrawUsage,
  Float32BufferAttribute,
  IcosahedronGeometry,
  InstancedMesh,
  Matrix4,
  MeshStandardMaterial,
  Quaternion,
  SRGBColorSpace,
  Vector3,
} from 'three';

function octahedralBone() {
  const w = 0.1;
  const y = 0.1;
  const ring = [
    [w, y, w],
    [w, y, -w],
    [-w, y, -w],
    [-w, y, w],
  ];
  const head = [0, 0, 0];
  const tail = [0, 1, 0];
  const pos = [];
  for (let k = 0; k < 4; k++) {
    const a = ring[k];
    const b = ring[(k + 1) % 4];
    pos.push(...head, ...b, ...a, ...tail, ...a, ...b);
  }
  const g = new BufferGeometry();
  g.setAttribute('position', new Float32BufferAttribute(pos, 3));
  g.computeVertexNormals(); // non-indexed: flat normals
  return g;
}

const BONE = octahedralBone();
const BALL = new IcosahedronGeometry(1, 2);

/** '#rrggbb' lightened (k > 1) or darkened (k < 1) as quatrig's _shade does, on the sRGB values. */
export function shade(hex, k) {
  const v = [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16) / 255);
  const c = v.map((x) => Math.min(1, Math.max(0, k < 1 ? x * k : x + (1 - x) * (k - 1))));
  return new Color().setRGB(c[0], c[1], c[2], SRGBColorSpace);
}

export class SkeletonOverlay {
  /**
   * @param {Object3D[]} joints  the joint nodes, in quatrig's skeleton order
   * @param {{parents:number[], hidden:boolean[], endSites:boolean[], size:number, color:string}} info
   */
  constructor(joints, info) {
    this.joints = joints;
    const n = joints.length;
    this.parents = info.parents ?? joints.map((j) => joints.indexOf(j.parent));
    this.hidden = info.hidden ?? new Array(n).fill(false);
    this.endSites = info.endSites ?? new Array(n).fill(false);
    this.size = info.size;
    this.bones = [];
    for (let c = 0; c < n; c++) {
      const p = this.parents[c];
      if (p >= 0 && !this.hidden[p]) this.bones.push([p, c]);
    }
    this.balls = [];
    for (let j = 0; j < n; j++) if (!this.endSites[j] && !this.hidden[j]) this.balls.push(j);
    const hex = /^#[0-9a-f]{6}$/i.test(info.color ?? '') ? info.color : '#4c9be8';
    const color = shade(hex, 1); // a hex string is sRGB: three converts it to its linear working space
    const ballColor = shade(hex, 1.35);
    this.boneMesh = new InstancedMesh(
      BONE,
      new MeshStandardMaterial({ color, flatShading: true, roughness: 0.7, metalness: 0.0 }),
      Math.max(this.bones.length, 1),
    );
    this.ballMesh = new InstancedMesh(
      BALL,
      new MeshStandardMaterial({ color: ballColor, roughness: 0.5, metalness: 0.0 }),
      Math.max(this.balls.length, 1),
    );
    for (const m of [this.boneMesh, this.ballMesh]) {
      m.instanceMatrix.setUsage(DynamicDrawUsage);
      m.frustumCulled = false;
      m.count = 0;
      m.name = 'quatrig-skeleton';
    }
    this.positions = joints.map(() => new Vector3());
    this.rotations = joints.map(() => new Quaternion());
    this._m = new Matrix4();
    this._x = new Vector3();
    this._y = new Vector3();
    this._z = new Vector3();
  }

  get objects() {
    return [this.boneMesh, this.ballMesh];
  }

  /** Read the joints' world positions and rotations (matrixWorld must be current). */
  read() {
    const s = new Vector3();
    for (let j = 0; j < this.joints.length; j++) {
      this.joints[j].matrixWorld.decompose(this.positions[j], this.rotations[j], s);
    }
  }

  /** Re-pose the bones and spheres from the joints' world matrices. */
  update() {
    this.read();
    const s = this.size;
    let k = 0;
    for (const [p, c] of this.bones) {
      const head = this.positions[p];
      const tail = this.positions[c];
      const y = this._y.subVectors(tail, head);
      const length = y.length();
      if (length <= 1e-6 * s) continue;
      y.divideScalar(length);
      const half = Math.min(Math.max(0.1 * length, Math.min(0.016 * s, 0.3 * length)), 0.028 * s);
      const width = half / (0.1 * length);
      // roll from the owner joint's X axis (the bone twists with the joint)
      const x = this._x.set(1, 0, 0).applyQuaternion(this.rotations[p]);
      x.addScaledVector(y, -x.dot(y));
      if (x.length() < 1e-6) x.set(Math.abs(y.y) < 0.9 ? 0 : 1, Math.abs(y.y) < 0.9 ? 1 : 0, 0).cross(y);
      x.normalize();
      const z = this._z.crossVectors(x, y);
      const wl = width * length;
      this._m.set(
        x.x * wl, y.x * length, z.x * wl, head.x,
        x.y * wl, y.y * length, z.y * wl, head.y,
        x.z * wl, y.z * length, z.z * wl, head.z,
        0, 0, 0, 1,
      ); // prettier-ignore
      this.boneMesh.setMatrixAt(k++, this._m);
    }
    this.boneMesh.count = k;
    this.boneMesh.instanceMatrix.needsUpdate = true;
    k = 0;
    for (const j of this.balls) {
      const r = 0.016 * s * (this.parents[j] < 0 ? 1.4 : 1);
      const q = this.positions[j];
      this._m.set(r, 0, 0, q.x, 0, r, 0, q.y, 0, 0, r, q.z, 0, 0, 0, 1);
      this.ballMesh.setMatrixAt(k++, this._m);
    }
    this.ballMesh.count = k;
    this.ballMesh.instanceMatrix.needsUpdate = true;
  }

  setVisible(v) {
    this.boneMesh.visible = v;
    this.ballMesh.visible = v;
  }

  /** Draw over the mesh (x-ray) or depth-tested with it. */
  setInFront(front) {
    for (const m of this.objects) {
      m.material.depthTest = !front;
      m.material.transparent = front;
      m.material.opacity = front ? 0.85 : 1;
      m.renderOrder = front ? 10 : 0;
    }
  }

  dispose() {
    for (const m of this.objects) {
      m.material.dispose();
      m.dispose();
    }
  }
}
