// quatrig's orbit camera (src/quatrig/render/camera.py) in three.js terms: a target, a distance, yaw and
// pitch (radians, Y up; yaw 0 pitch 0 looks from +Z), a vertical field of view.  The same numbers give the
// same picture on both sides, which the tests use to compare joint pixels with quatrig's own projection.
import { Vector3 } from 'three';

/** Eye position of an orbit camera {target, distance, yaw, pitch}. */
export function eyeOf(c) {
  const cp = Math.cos(c.pitch);
  return new Vector3(
    c.target[0] + c.distance * Math.sin(c.yaw) * cp,
    c.target[1] + c.distance * Math.sin(c.pitch),
    c.target[2] + c.distance * Math.cos(c.yaw) * cp,
  );
}

/** Put a PerspectiveCamera (and OrbitControls) where quatrig's Camera(c) is, for a width/height aspect. */
export function applyOrbit(camera, controls, c, aspect) {
  camera.fov = (c.fov * 180) / Math.PI;
  camera.aspect = aspect;
  camera.near = c.near ?? Math.max(c.distance * 0.01, 1e-4);
  camera.far = c.far ?? c.distance * 50;
  camera.up.set(0, 1, 0);
  camera.position.copy(eyeOf(c));
  controls.target.set(c.target[0], c.target[1], c.target[2]);
  camera.lookAt(controls.target);
  camera.updateProjectionMatrix();
  controls.update();
}

/** The orbit camera back in quatrig's terms (after the user orbited, panned or zoomed). */
export function orbitOf(camera, controls) {
  const t = controls.target;
  const d = camera.position.clone().sub(t);
  const distance = d.length();
  return {
    target: [t.x, t.y, t.z],
    distance,
    yaw: Math.atan2(d.x, d.z),
    pitch: Math.asin(Math.max(-1, Math.min(1, d.y / Math.max(distance, 1e-12)))),
    fov: (camera.fov * Math.PI) / 180,
    near: camera.near,
    far: camera.far,
  };
}

/**
 * Camera.frame of quatrig: aim at the box lo..hi (grown by pad) and back off until its 8 corners are in
 * view shrunk by margin, keeping yaw, pitch and fov.  For a corner at (x, y, z) in the camera basis:
 * d >= z + |x| / tan(fov_x/2), z + |y| / tan(fov_y/2).
 */
export function frameBox(lo, hi, { yaw, pitch, fov, margin = 1.02, pad = null }, aspect) {
  const ext = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  const grow = pad ?? (margin > 1 ? 0.03 * ext : 0);
  const a = lo.map((v) => v - grow);
  const b = hi.map((v) => v + grow);
  const target = [0, 1, 2].map((k) => (a[k] + b[k]) / 2);
  const cp = Math.cos(pitch);
  const back = new Vector3(Math.sin(yaw) * cp, Math.sin(pitch), Math.cos(yaw) * cp); // -forward
  const fwd = back.clone().negate();
  let side = new Vector3().crossVectors(fwd, new Vector3(0, 1, 0));
  if (side.length() < 1e-9) side = new Vector3().crossVectors(fwd, new Vector3(0, 0, 1));
  side.normalize();
  const up = new Vector3().crossVectors(side, fwd);
  const ty = Math.tan(fov / 2) / margin;
  const tx = ty * aspect;
  let need = 0;
  for (const x of [a[0], b[0]]) {
    for (const y of [a[1], b[1]]) {
      for (const z of [a[2], b[2]]) {
        const rel = new Vector3(x - target[0], y - target[1], z - target[2]);
        const r = rel.dot(side);
        const u = rel.dot(up);
        const k = rel.dot(back);
        need = Math.max(need, k + Math.abs(r) / tx, k + Math.abs(u) / ty);
      }
    }
  }
  const diag = Math.hypot(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
  const distance = Math.max(need, Math.max(diag / 2, 1e-3) * 1.05, 1e-3);
  return { target, distance, yaw, pitch, fov, near: null, far: null };
}
