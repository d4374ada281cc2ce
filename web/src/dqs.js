// Dual quaternion skinning (Kavan, Collins, Žára, O'Sullivan 2008) for three.js materials, which skin with
// LBS only.  The material's vertex shader is patched through onBeforeCompile: each of the four bone matrices
// M = [R·S | t] (three's boneMatrices: bone.matrixWorld · boneInverse) becomes a unit dual quaternion of
// (R, t) and a stretch S = Rᵀ·A (A the 3×3 part; R its columns normalised).  Influences whose rotation lies
// in the other hemisphere of the largest-weight influence's (the pivot) are negated, the dual quaternions
// are blended and normalised, the stretches blended linearly (two-phase skinning):
//     p' = B⁻¹ · (rotate(r̂, Σwᵢ Sᵢ · (B p)) + t̂),  t̂ = 2 (d̂ r̂*).xyz,  B = bindMatrix.
// With a single influence, or all influences equal, this is exactly LBS.

const PARS = /* glsl */ `
#ifdef USE_SKINNING
vec4 qtMul(vec4 a, vec4 b) {
  return vec4(a.w * b.xyz + b.w * a.xyz + cross(a.xyz, b.xyz), a.w * b.w - dot(a.xyz, b.xyz));
}
vec3 qtRotate(vec4 q, vec3 v) {
  return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v);
}
vec4 qtFromMat3(mat3 m) { // (x, y, z, w) of a rotation matrix; m[c][r] is row r, column c
  float tr = m[0][0] + m[1][1] + m[2][2];
  if (tr > 0.0) {
    float s = sqrt(tr + 1.0) * 2.0;
    return vec4((m[1][2] - m[2][1]) / s, (m[2][0] - m[0][2]) / s, (m[0][1] - m[1][0]) / s, 0.25 * s);
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    float s = sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2.0;
    return vec4(0.25 * s, (m[1][0] + m[0][1]) / s, (m[2][0] + m[0][2]) / s, (m[1][2] - m[2][1]) / s);
  } else if (m[1][1] > m[2][2]) {
    float s = sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2.0;
    return vec4((m[1][0] + m[0][1]) / s, 0.25 * s, (m[2][1] + m[1][2]) / s, (m[2][0] - m[0][2]) / s);
  }
  float s = sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2.0;
  return vec4((m[2][0] + m[0][2]) / s, (m[2][1] + m[1][2]) / s, 0.25 * s, (m[0][1] - m[1][0]) / s);
}
vec3 qtUnit(vec3 c, vec3 fallback) {
  float l = length(c);
  return l > 1e-12 ? c / l : fallback;
}
void qtDecompose(mat4 m, out vec4 r, out vec4 d, out mat3 s) {
  mat3 a = mat3(m);
  mat3 rot = mat3(qtUnit(a[0], vec3(1.0, 0.0, 0.0)), qtUnit(a[1], vec3(0.0, 1.0, 0.0)),
                  qtUnit(a[2], vec3(0.0, 0.0, 1.0)));
  r = normalize(qtFromMat3(rot));
  s = transpose(rot) * a;
  d = 0.5 * qtMul(vec4(m[3].xyz, 0.0), r);
}
#endif
`;

const BLEND = /* glsl */ `
#ifdef USE_SKINNING
  vec4 qtR0, qtR1, qtR2, qtR3, qtD0, qtD1, qtD2, qtD3;
  mat3 qtS0, qtS1, qtS2, qtS3;
  qtDecompose(boneMatX, qtR0, qtD0, qtS0);
  qtDecompose(boneMatY, qtR1, qtD1, qtS1);
  qtDecompose(boneMatZ, qtR2, qtD2, qtS2);
  qtDecompose(boneMatW, qtR3, qtD3, qtS3);
  vec4 qtPivot = qtR0;
  float qtBest = skinWeight.x;
  if (skinWeight.y > qtBest) { qtBest = skinWeight.y; qtPivot = qtR1; }
  if (skinWeight.z > qtBest) { qtBest = skinWeight.z; qtPivot = qtR2; }
  if (skinWeight.w > qtBest) { qtBest = skinWeight.w; qtPivot = qtR3; }
  vec4 qtW = skinWeight * vec4(
    dot(qtR0, qtPivot) < 0.0 ? -1.0 : 1.0, dot(qtR1, qtPivot) < 0.0 ? -1.0 : 1.0,
    dot(qtR2, qtPivot) < 0.0 ? -1.0 : 1.0, dot(qtR3, qtPivot) < 0.0 ? -1.0 : 1.0);
  vec4 qtBR = qtW.x * qtR0 + qtW.y * qtR1 + qtW.z * qtR2 + qtW.w * qtR3;
  vec4 qtBD = qtW.x * qtD0 + qtW.y * qtD1 + qtW.z * qtD2 + qtW.w * qtD3;
  mat3 qtBS = skinWeight.x * qtS0 + skinWeight.y * qtS1 + skinWeight.z * qtS2 + skinWeight.w * qtS3;
  float qtN = max(length(qtBR), 1e-12);
  qtBR /= qtN;
  qtBD /= qtN;
  vec3 qtBT = 2.0 * (qtBR.w * qtBD.xyz - qtBD.w * qtBR.xyz + cross(qtBR.xyz, qtBD.xyz));
#endif
`;

const NORMAL = /* glsl */ `
#ifdef USE_SKINNING
  objectNormal = (bindMatrixInverse * vec4(qtRotate(qtBR, (bindMatrix * vec4(objectNormal, 0.0)).xyz), 0.0)).xyz;
  #ifdef USE_TANGENT
  objectTangent = (bindMatrixInverse * vec4(qtRotate(qtBR, (bindMatrix * vec4(objectTangent, 0.0)).xyz), 0.0)).xyz;
  #endif
#endif
`;

const POSITION = /* glsl */ `
#ifdef USE_SKINNING
  vec3 qtP = qtBS * (bindMatrix * vec4(transformed, 1.0)).xyz;
  transformed = (bindMatrixInverse * vec4(qtRotate(qtBR, qtP) + qtBT, 1.0)).xyz;
#endif
`;

function patch(shader) {
  const v = shader.vertexShader;
  for (const chunk of ['skinning_pars_vertex', 'skinbase_vertex', 'skinning_vertex']) {
    if (!v.includes(`#include <${chunk}>`)) throw new Error(`DQS: the material's shader has no ${chunk}`);
  }
  shader.vertexShader = v
    .replace('#include <skinning_pars_vertex>', `#include <skinning_pars_vertex>\n${PARS}`)
    .replace('#include <skinbase_vertex>', `#include <skinbase_vertex>\n${BLEND}`)
    .replace('#include <skinnormal_vertex>', NORMAL)
    .replace('#include <skinning_vertex>', POSITION);
}

/** A copy of a (skinned mesh's) material that skins with dual quaternions; textures are shared. */
export function dqsMaterial(material) {
  const m = material.clone();
  m.onBeforeCompile = patch;
  m.customProgramCacheKey = () => 'quatrig-dqs';
  m.name = `${material.name || 'material'} (DQS)`;
  return m;
}

/** The GLSL pieces, for tests and for anyone patching their own materials. */
export const DQS_GLSL = { PARS, BLEND, NORMAL, POSITION };
