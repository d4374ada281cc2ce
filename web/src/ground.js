// The ground as quatrig's renderer draws it (src/quatrig/render/shaders.py GROUND_FS): a square at the
// figures' lowest point, a procedural grid (minor lines every `spacing`, major every 5) fading into the
// background from 45 % of its half size to its edge.  Colours are display values, written as they are.
import { DoubleSide, Mesh, PlaneGeometry, ShaderMaterial, Vector2, Vector3 } from 'three';

const VS = /* glsl */ `
varying vec2 vXZ;
void main() {
  vec4 world = modelMatrix * vec4(position, 1.0);
  vXZ = world.xz;
  gl_Position = projectionMatrix * viewMatrix * world;
}
`;

const FS = /* glsl */ `
uniform vec2 center;
uniform float halfSize;
uniform float spacing;
uniform float showGrid;
uniform vec3 floorColor;
uniform vec3 lineColor;
varying vec2 vXZ;
float grid(vec2 p, float s, float w) {
  vec2 g = abs(fract(p / s - 0.5) - 0.5) / fwidth(p / s);
  return 1.0 - clamp(min(g.x, g.y) / w, 0.0, 1.0);
}
void main() {
  float r = length(vXZ - center) / halfSize;
  float fade = 1.0 - smoothstep(0.45, 1.0, r);
  vec3 c = floorColor;
  if (showGrid > 0.5) {
    float minor = grid(vXZ, spacing, 1.0) * 0.3;
    float major = grid(vXZ, spacing * 5.0, 1.2) * 0.7;
    c = mix(c, lineColor, max(minor, major) * (0.35 + 0.65 * fade));
  }
  gl_FragColor = vec4(c, fade);
}
`;

/** A ground mesh for {y, centre: [x, z], half, spacing} (world units). */
export function groundMesh(g) {
  const material = new ShaderMaterial({
    vertexShader: VS,
    fragmentShader: FS,
    uniforms: {
      center: { value: new Vector2(g.centre[0], g.centre[1]) },
      halfSize: { value: g.half },
      spacing: { value: g.spacing },
      showGrid: { value: 1.0 },
      // quatrig: background_bottom · 0.35 + (0.27, 0.29, 0.32) · 0.65, and (0.62, 0.66, 0.72)
      floorColor: { value: new Vector3(0.2105, 0.2265, 0.2535) },
      lineColor: { value: new Vector3(0.62, 0.66, 0.72) },
    },
    transparent: true,
    depthWrite: false,
    side: DoubleSide,
  });
  const mesh = new Mesh(new PlaneGeometry(2 * g.half, 2 * g.half), material);
  mesh.rotation.x = -Math.PI / 2;
  mesh.position.set(g.centre[0], g.y, g.centre[1]);
  mesh.renderOrder = -1;
  mesh.name = 'quatrig-ground';
  return mesh;
}
