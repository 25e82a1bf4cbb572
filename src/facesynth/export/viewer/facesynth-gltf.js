// facesynth's GLB in three.js: material variants and expression blends with their textures.
//
// A facesynth GLB holds the neutral as the mesh, every other expression as a morph target named
// after it (mesh.extras.targetNames) and every expression's own textures as a material variant
// of the same name (KHR_materials_variants). A morph target cannot change a texture; this module
// does what facesynth's own renderer and studio do (Pighin et al. 1998, §4): the blend's geometry
// from the morph targets, its colour from every expression's texture mixed per pixel by the same
// weights.
//
//   import * as THREE from 'three';
//   import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
//   import { expressionNames, selectVariant, blendExpressions } from './facesynth-gltf.js';
//
//   const gltf = await new GLTFLoader().loadAsync('me.glb');
//   scene.add(gltf.scene);
//   await selectVariant(gltf, 'smile');          // the GLB's own (lit) materials, the smile's photos
//   await blendExpressions(gltf, { smile: 1 });  // or: unlit blend materials, morphs set to match
//   await blendExpressions(gltf, { smile: 0.5, 'lips-pressed': 0.5 });
//
// Weights are normalised to sum to 1 (the paper's blends are affine); the neutral takes what the
// others leave. Works with three.js r150 and newer (GLTFLoader keeps unknown extensions in
// userData, which is where the variants' mappings are read from).

const VARIANTS = 'KHR_materials_variants';

/** The expression (= material variant) names of a loaded facesynth GLB, the neutral first. */
export function expressionNames(gltf) {
  const ext = gltf.userData?.gltfExtensions?.[VARIANTS];
  return ext ? ext.variants.map((v) => v.name) : [];
}

function meshes(gltf) {
  const out = [];
  gltf.scene.traverse((o) => {
    if (o.isMesh) out.push(o);
  });
  return out;
}

function variantIndex(gltf, name) {
  const names = expressionNames(gltf);
  const index = names.indexOf(name);
  if (index < 0) {
    throw new Error(`no expression ${JSON.stringify(name)} in this GLB; it has ${JSON.stringify(names)}`);
  }
  return index;
}

async function variantMaterial(gltf, mesh, index) {
  const mappings = mesh.userData?.gltfExtensions?.[VARIANTS]?.mappings ?? [];
  const mapping = mappings.find((m) => m.variants.includes(index));
  if (mapping === undefined) return null;
  return gltf.parser.getDependency('material', mapping.material);
}

/** Draw every primitive with the materials of expression `name` (the GLB's own materials). */
export async function selectVariant(gltf, name) {
  const index = variantIndex(gltf, name);
  await Promise.all(
    meshes(gltf).map(async (mesh) => {
      if (mesh.userData.facesynthOriginal === undefined) mesh.userData.facesynthOriginal = mesh.material;
      const material = await variantMaterial(gltf, mesh, index);
      mesh.material = material ?? mesh.userData.facesynthOriginal;
    }),
  );
}

function normalised(gltf, weights) {
  const names = expressionNames(gltf);
  const unknown = Object.keys(weights).filter((n) => !names.includes(n));
  if (unknown.length) throw new Error(`unknown expressions ${JSON.stringify(unknown)}; the GLB has ${JSON.stringify(names)}`);
  const w = names.map((n) => Number(weights[n] ?? 0));
  const others = w.slice(1).reduce((a, b) => a + b, 0);
  if (weights[names[0]] === undefined) w[0] = Math.max(0, 1 - others);
  const total = w.reduce((a, b) => a + b, 0);
  if (!(total > 0)) throw new Error('weights: expected some positive weight');
  return w.map((x) => x / total);
}

async function blendMaterial(gltf, mesh, THREE) {
  if (mesh.userData.facesynthBlend) return mesh.userData.facesynthBlend;
  const names = expressionNames(gltf);
  const maps = await Promise.all(
    names.map(async (_, i) => (await variantMaterial(gltf, mesh, i))?.map ?? mesh.material.map ?? null),
  );
  const material = new THREE.MeshBasicMaterial({ map: maps[0] });
  const uniforms = {};
  maps.forEach((map, i) => {
    uniforms[`fsMap${i}`] = { value: map };
    uniforms[`fsWeight${i}`] = { value: i === 0 ? 1 : 0 };
  });
  material.onBeforeCompile = (shader) => {
    Object.assign(shader.uniforms, uniforms);
    const declare = maps.map((_, i) => `uniform sampler2D fsMap${i};\nuniform float fsWeight${i};`).join('\n');
    const mix = maps.map((_, i) => `fsWeight${i} * texture2D(fsMap${i}, vMapUv)`).join(' + ');
    shader.fragmentShader = `${declare}\n${shader.fragmentShader}`.replace(
      '#include <map_fragment>',
      `diffuseColor *= ${mix};`,
    );
  };
  material.customProgramCacheKey = () => `facesynth-blend-${maps.length}`;
  material.userData.facesynthUniforms = uniforms;
  mesh.userData.facesynthBlend = material;
  return material;
}

/**
 * Show the blend `weights` (expression name -> weight): the morph targets set to the weights,
 * every material replaced by an unlit one that mixes the expressions' textures per pixel by the
 * same weights (the photographs carry their own light). `THREE` defaults to the module's import.
 */
export async function blendExpressions(gltf, weights, THREE = undefined) {
  const three = THREE ?? (await import('three'));
  const w = normalised(gltf, weights);
  const names = expressionNames(gltf);
  await Promise.all(
    meshes(gltf).map(async (mesh) => {
      const material = await blendMaterial(gltf, mesh, three);
      w.forEach((x, i) => {
        const u = material.userData.facesynthUniforms[`fsWeight${i}`];
        if (u) u.value = x;
      });
      mesh.material = material;
      if (mesh.morphTargetDictionary && mesh.morphTargetInfluences) {
        for (const [name, k] of Object.entries(mesh.morphTargetDictionary)) {
          const i = names.indexOf(name);
          mesh.morphTargetInfluences[k] = i > 0 ? w[i] : 0;
        }
      }
    }),
  );
}
