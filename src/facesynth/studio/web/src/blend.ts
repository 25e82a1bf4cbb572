// Real-time rendering of a blend of the subject's expressions (§4): the blended geometry, every
// expression's texture sampled per fragment and mixed with the per-vertex weights interpolated
// across each triangle (the paper's per-expression render passes, in one pass). The weights
// themselves come from the server (global, regional or painted: the library computes them).
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { f32, getJSON, u32 } from "./api";

export interface SubjectGeometry {
  name: string;
  names: string[];
  neutral: string;
  n_vertices: number;
  split_vertex: string;
  uv: string;
  groups: { material: string; index: string; lod: string; lod2: string }[];
  positions: Record<string, string>;
  textures: Record<string, Record<string, string | null>>;
  regions: { names: string[]; memberships: string };
  eyes: Record<string, number[]>;
  face_vertices: number;
}

export const MAX_EXPRESSIONS = 12; // 3 vec4 weight attributes; 12 samplers fit WebGL's 16

function shaderSource(nVec: number, nTex: number, viewDependent = false): { vertexShader: string; fragmentShader: string } {
  const idx = [...Array(nVec).keys()];
  const vertexShader = `
uniform float uUseGlobal;
${idx.map((i) => `attribute vec4 w${i};\nvarying vec4 vW${i};\nuniform vec4 uG${i};`).join("\n")}
varying vec2 vUv;
void main() {
  vUv = uv;
  ${idx.map((i) => `vW${i} = mix(w${i}, uG${i}, uUseGlobal);`).join("\n  ")}
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;
  const tex = [...Array(nTex).keys()];
  // View-dependent texturing (§3.3): each expression's photographs, tile k of vt_e holding
  // photograph k's colours and its weight m_k in alpha, mixed with the view weights V_k.
  const viewBlend = viewDependent
    ? `
uniform float uVD;
${tex.map((e) => `uniform sampler2D vt${e};\nuniform vec4 uV${e};\nuniform float uK${e};`).join("\n")}
vec3 viewBlend(sampler2D s, vec4 V, float K, vec3 fallback) {
  vec3 acc = vec3(0.0);
  float ws = 0.0;
  for (int k = 0; k < 4; k++) {
    if (float(k) >= K) break;
    float vk = V[k];
    if (vk <= 0.0) continue;
    vec4 a = texture2D(s, vec2((float(k) + clamp(vUv.x, 0.001, 0.999)) / K, vUv.y));
    acc += vk * a.a * a.rgb;
    ws += vk * a.a;
  }
  return ws > 1e-3 ? acc / ws : fallback;
}`
    : "";
  const sample = (e: number) =>
    viewDependent
      ? `{ vec3 ce = texture2D(t${e}, vUv).rgb; if (uVD > 0.5) ce = viewBlend(vt${e}, uV${e}, uK${e}, ce); c += w * ce; }`
      : `c += w * texture2D(t${e}, vUv).rgb;`;
  const fragmentShader = `
${tex.map((e) => `uniform sampler2D t${e};`).join("\n")}
${idx.map((i) => `varying vec4 vW${i};`).join("\n")}
varying vec2 vUv;
${viewBlend}
void main() {
  // Expressions with no weight here are not sampled (most of a blend is 1-3 expressions at any
  // fragment). The textures have no mipmaps, so sampling inside the branches is well defined.
  vec3 c = vec3(0.0);
  float w;
  ${tex.map((e) => `w = vW${e >> 2}.${"xyzw"[e & 3]}; if (abs(w) > 1e-4) ${sample(e)}`).join("\n  ")}
  gl_FragColor = vec4(clamp(c, 0.0, 1.0), 1.0);
}`;
  return { vertexShader, fragmentShader };
}

interface ViewTextureInfo {
  url: string;
  views: string[];
  directions: number[][];
  size: number;
}

/** The paper's view weights (§3.3) for unit view direction ``d`` and photo directions: the two
 * nearest photographs, ``V_k = d . d_k - d_l . d_{l+1}`` (facesynth.texture.view_weights). */
function viewWeights(d: THREE.Vector3, dirs: THREE.Vector3[]): number[] {
  const out = dirs.map(() => 0);
  if (dirs.length === 1) return [1];
  const sim = dirs.map((x) => x.dot(d));
  const order = sim.map((_, i) => i).sort((a, b) => sim[b] - sim[a]);
  const [a, b] = order;
  const base = dirs[a].dot(dirs[b]);
  out[a] = Math.max(sim[a] - base, 0);
  out[b] = Math.max(sim[b] - base, 0);
  if (out[a] + out[b] <= 0) out[a] = 1;
  return out;
}

export class BlendRenderer {
  readonly canvas: HTMLCanvasElement;
  readonly renderer: THREE.WebGLRenderer;
  readonly scene = new THREE.Scene();
  readonly camera = new THREE.PerspectiveCamera(24, 1, 1, 1000);
  readonly controls: OrbitControls;
  readonly head = new THREE.Group();
  readonly body = new THREE.Group();
  readonly brushCursor: THREE.Mesh;
  geometry: SubjectGeometry | null = null;
  names: string[] = [];
  E = 0;
  V = 0;
  private positions: Float32Array<ArrayBuffer>[] = [];
  neutral: Float32Array<ArrayBuffer> = new Float32Array(0);
  private split: Uint32Array<ArrayBuffer> = new Uint32Array(0);
  private blended = new Float32Array(0);
  private posAttr: THREE.BufferAttribute | null = null;
  private wAttrs: THREE.BufferAttribute[] = [];
  /** (E, V) per-vertex weights, row-major by expression. */
  weights = new Float32Array(0);
  /** A global (E,) column that overrides the per-vertex weights (playback), or null. */
  private global: Float32Array | null = null;
  /** (V, 3) positions drawn instead of the blend's (a rig's pose, computed by the server), or null. */
  private override: Float32Array | null = null;
  private gaze: [number, number] = [0, 0];
  private pose: { rotation: number[]; translation: number[] } = { rotation: [0, 0, 0], translation: [0, 0, 0] };
  private eyes: Uint32Array[] = [];
  readonly meshes: THREE.Mesh[] = [];
  faceMesh: THREE.Mesh | null = null;
  readonly centre = new THREE.Vector3();
  private dirtyGeometry = true;
  private dirty = true;
  private running = false;
  /** Timestamps (ms) of rendered frames and the work (ms) each took, for frame-time measurement. */
  readonly frames: { t: number; work: number }[] = [];
  onBeforeFrame: ((now: number) => void) | null = null;
  /** Render every animation frame, changed or not (for measuring frame times). */
  continuous = false;
  /** Resolution scale of the drawing buffer: lowered while frames are slow (software WebGL),
   * back to full when the view is still. */
  resolution = 1;
  /** Per expression: its photographs' directions (model frame), when view textures exist. */
  private viewDirs: THREE.Vector3[][] | null = null;
  get hasViewTextures(): boolean {
    return this.viewDirs !== null;
  }
  /** Whether the face is textured view-dependently (§3.3); needs every expression's view textures. */
  viewDependent = false;
  /** Level of detail drawn: 0 full, 1 and 2 lighter (15 % and 6 % of the triangles, same vertices). */
  detail = 0;
  private lastFrame = 0;
  private slow: number[] = [];
  private stillTimer = 0;

  constructor() {
    this.renderer = new THREE.WebGLRenderer({ antialias: false });
    this.renderer.setPixelRatio(1);
    this.renderer.setClearColor(0x202226);
    this.canvas = this.renderer.domElement;
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.addEventListener("change", () => (this.dirty = true));
    this.scene.add(this.head);
    this.head.add(this.body);
    this.head.matrixAutoUpdate = false;
    this.brushCursor = new THREE.Mesh(
      new THREE.RingGeometry(0.9, 1.0, 48),
      new THREE.MeshBasicMaterial({ color: 0x4fa3ff, side: THREE.DoubleSide, depthTest: false, transparent: true }),
    );
    this.brushCursor.visible = false;
    this.brushCursor.renderOrder = 10;
    this.scene.add(this.brushCursor);
    new ResizeObserver(() => this.resize()).observe(this.canvas);
  }

  /** Loads the subject's geometry and textures (once; later calls reuse them). */
  async load(): Promise<void> {
    if (this.geometry) return;
    const g = await getJSON<SubjectGeometry>("/api/subject/geometry");
    if (g.names.length > MAX_EXPRESSIONS)
      throw new Error(`the real-time view blends up to ${MAX_EXPRESSIONS} expressions; the subject has ${g.names.length}`);
    this.geometry = g;
    this.names = g.names;
    this.E = g.names.length;
    this.V = g.n_vertices;
    this.positions = g.names.map((n) => f32(g.positions[n]));
    this.neutral = this.positions[g.names.indexOf(g.neutral)];
    this.split = u32(g.split_vertex);
    this.eyes = Object.values(g.eyes).map((ids) => Uint32Array.from(ids));
    const R = this.split.length;
    this.blended = new Float32Array(this.V * 3);
    this.posAttr = new THREE.BufferAttribute(new Float32Array(R * 3), 3).setUsage(THREE.DynamicDrawUsage);
    const uvAttr = new THREE.BufferAttribute(f32(g.uv), 2);
    const nVec = Math.ceil(this.E / 4);
    this.wAttrs = [...Array(nVec).keys()].map(() =>
      new THREE.BufferAttribute(new Float32Array(R * 4), 4).setUsage(THREE.DynamicDrawUsage),
    );
    this.weights = new Float32Array(this.E * this.V);
    this.weights.fill(1, g.names.indexOf(g.neutral) * this.V, (g.names.indexOf(g.neutral) + 1) * this.V);
    const loader = new THREE.TextureLoader();
    const cache = new Map<string, Promise<THREE.Texture>>();
    const texture = (file: string): Promise<THREE.Texture> => {
      let p = cache.get(file);
      if (!p) {
        // Bilinear without mipmaps: software WebGL pays dearly for trilinear filtering, and the
        // face's texture is seldom minified more than 2x in this view.
        p = loader.loadAsync(`/api/subject/files/${encodeURIComponent(file)}`).then((t) => {
          t.generateMipmaps = false;
          t.minFilter = THREE.LinearFilter;
          return t;
        });
        cache.set(file, p);
      }
      return p;
    };
    const { vertexShader, fragmentShader } = shaderSource(nVec, this.E);
    for (const group of g.groups) {
      const files = g.names.map((n) => g.textures[n][group.material] ?? g.textures[g.neutral][group.material]);
      if (files.every((f) => !f)) continue;
      const first = files.find((f) => f) as string;
      const uniforms: Record<string, THREE.IUniform> = { uUseGlobal: { value: 0 } };
      for (let i = 0; i < nVec; i++) uniforms[`uG${i}`] = { value: new THREE.Vector4() };
      const textures = await Promise.all(files.map((f) => texture(f ?? first)));
      textures.forEach((t, e) => (uniforms[`t${e}`] = { value: t }));
      const material = new THREE.ShaderMaterial({ uniforms, vertexShader, fragmentShader });
      const geo = new THREE.BufferGeometry();
      geo.setAttribute("position", this.posAttr);
      geo.setAttribute("uv", uvAttr);
      this.wAttrs.forEach((a, i) => geo.setAttribute(`w${i}`, a));
      const full = new THREE.BufferAttribute(u32(group.index), 1);
      geo.setIndex(full);
      const mesh = new THREE.Mesh(geo, material);
      mesh.userData.levels = [full, new THREE.BufferAttribute(u32(group.lod), 1), new THREE.BufferAttribute(u32(group.lod2), 1)];
      mesh.frustumCulled = false;
      mesh.name = group.material;
      // Face and scalp first: the depth test then rejects the hidden mouth and eye interiors
      // before they are shaded.
      mesh.renderOrder = group.material === "M_Face" ? 0 : group.material === "M_BackHead" ? 1 : 2;
      this.body.add(mesh);
      this.meshes.push(mesh);
      if (group.material === "M_Face" || !this.faceMesh) this.faceMesh = mesh;
    }
    await this.loadViewTextures(nVec).catch(() => (this.viewDirs = null));
    // The face's centre (the template's face part, sent by the server): the pivot of head
    // poses and the camera's target.
    const n = Math.min(this.V, g.face_vertices);
    const lo = [Infinity, Infinity, Infinity];
    const hi = [-Infinity, -Infinity, -Infinity];
    for (let v = 0; v < n; v++)
      for (let k = 0; k < 3; k++) {
        lo[k] = Math.min(lo[k], this.neutral[v * 3 + k]);
        hi[k] = Math.max(hi[k], this.neutral[v * 3 + k]);
      }
    this.centre.set((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    this.resetView();
    this.setVertexWeights(this.weights);
  }

  /** Replaces the face's material by the view-dependent one when every expression has view
   * textures and the GPU has texture units for two textures per expression. */
  private async loadViewTextures(nVec: number): Promise<void> {
    const g = this.geometry!;
    const face = this.faceMesh;
    if (face?.name !== "M_Face" || 2 * this.E > this.renderer.capabilities.maxTextures) return;
    const infos = await Promise.all(g.names.map((n) => getJSON<ViewTextureInfo>(`/api/expressions/${encodeURIComponent(n)}/view_textures`)));
    if (infos.some((i) => i.views.length < 1 || i.views.length > 4)) return;
    const loader = new THREE.TextureLoader();
    const textures = await Promise.all(
      infos.map((i) =>
        loader.loadAsync(i.url).then((t) => {
          t.generateMipmaps = false;
          t.minFilter = THREE.LinearFilter;
          t.wrapS = t.wrapT = THREE.ClampToEdgeWrapping;
          return t;
        }),
      ),
    );
    const old = face.material as THREE.ShaderMaterial;
    const uniforms: Record<string, THREE.IUniform> = { ...old.uniforms, uVD: { value: 1 } };
    infos.forEach((info, e) => {
      uniforms[`vt${e}`] = { value: textures[e] };
      uniforms[`uV${e}`] = { value: new THREE.Vector4(1, 0, 0, 0) };
      uniforms[`uK${e}`] = { value: info.views.length };
    });
    const { vertexShader, fragmentShader } = shaderSource(nVec, this.E, true);
    face.material = new THREE.ShaderMaterial({ uniforms, vertexShader, fragmentShader });
    this.viewDirs = infos.map((i) => i.directions.map((d) => new THREE.Vector3(d[0], d[1], d[2])));
    this.viewDependent = true;
  }

  setViewDependent(on: boolean): void {
    this.viewDependent = on && this.viewDirs !== null;
    const u = (this.faceMesh?.material as THREE.ShaderMaterial | undefined)?.uniforms;
    if (u?.uVD) u.uVD.value = this.viewDependent ? 1 : 0;
    this.dirty = true;
  }

  /** The view weights of every expression's photographs for the current camera and head pose. */
  private updateViewWeights(): void {
    const face = this.faceMesh;
    if (!this.viewDirs || !this.viewDependent || !face) return;
    this.head.updateMatrixWorld();
    const eye = this.camera.position.clone().applyMatrix4(this.head.matrixWorld.clone().invert());
    const d = eye.sub(this.centre).normalize();
    const u = (face.material as THREE.ShaderMaterial).uniforms;
    this.viewDirs.forEach((dirs, e) => {
      const V = viewWeights(d, dirs);
      (u[`uV${e}`].value as THREE.Vector4).set(V[0] ?? 0, V[1] ?? 0, V[2] ?? 0, V[3] ?? 0);
    });
  }

  resetView(azimuthDeg = 15, elevationDeg = 5): void {
    const a = THREE.MathUtils.degToRad(azimuthDeg);
    const e = THREE.MathUtils.degToRad(elevationDeg);
    const d = 80;
    this.camera.position.set(
      this.centre.x + d * Math.sin(a) * Math.cos(e),
      this.centre.y + d * Math.sin(e),
      this.centre.z + d * Math.cos(a) * Math.cos(e),
    );
    this.controls.target.copy(this.centre);
    this.controls.update();
    this.dirty = true;
  }

  /** Per-vertex weights (E, V) over ``names`` (row-major); the global override is cleared. */
  setVertexWeights(W: Float32Array): void {
    if (W.length !== this.E * this.V) throw new Error(`weights: expected ${this.E}x${this.V} values, got ${W.length}`);
    if (W !== this.weights) this.weights.set(W);
    this.global = null;
    const R = this.split.length;
    const V = this.V;
    for (let e = 0; e < this.E; e++) {
      const arr = this.wAttrs[e >> 2].array as Float32Array;
      const k = e & 3;
      const row = e * V;
      for (let r = 0; r < R; r++) arr[r * 4 + k] = W[row + this.split[r]];
    }
    this.wAttrs.forEach((a) => (a.needsUpdate = true));
    this.setUniforms(0);
    this.dirtyGeometry = true;
  }

  /** One weight column for every vertex (a global blend: playback and sliders). */
  setGlobal(column: ArrayLike<number>): void {
    this.global = Float32Array.from(column);
    this.setUniforms(1);
    this.dirtyGeometry = true;
  }

  private setUniforms(useGlobal: number): void {
    for (const m of this.meshes) {
      const u = (m.material as THREE.ShaderMaterial).uniforms;
      u.uUseGlobal.value = useGlobal;
      if (this.global)
        for (let i = 0; i * 4 < this.E; i++) {
          const g = this.global;
          (u[`uG${i}`].value as THREE.Vector4).set(g[i * 4] ?? 0, g[i * 4 + 1] ?? 0, g[i * 4 + 2] ?? 0, g[i * 4 + 3] ?? 0);
        }
    }
  }

  /** Draw these (V, 3) positions instead of blending the expressions' (null: blend again); the
   * weights still blend the textures. */
  setPositions(P: Float32Array | null): void {
    if (P && P.length !== this.V * 3) throw new Error(`positions: expected ${this.V}x3 values, got ${P.length}`);
    this.override = P ? Float32Array.from(P) : null;
    this.dirtyGeometry = true;
  }

  /** The person's rig as ARKit's 52 shapes (sparse displacements from the neutral), once loaded. */
  private rigShapes: { ids: Uint32Array; deltas: Float32Array }[] | null = null;

  /** Loads the rig's shapes (once) for setRigWeights; false when the project has no current rig. */
  async loadRig(): Promise<boolean> {
    if (this.rigShapes) return true;
    const r = await fetch("/api/rig/deltas");
    if (!r.ok) return false;
    const doc = (await r.json()) as { n_vertices: number; shapes: { ids: string; deltas: string }[] };
    if (doc.n_vertices !== this.V) return false;
    this.rigShapes = doc.shapes.map((s) => ({ ids: u32(s.ids), deltas: f32(s.deltas) }));
    return true;
  }

  /** Poses the rig by ARKit's 52 weights (loadRig first): the neutral plus each shape's
   * displacement times its weight, drawn instead of the blend (null: blend again). */
  setRigWeights(w: ArrayLike<number> | null): void {
    if (!w || !this.rigShapes) {
      this.setPositions(null);
      return;
    }
    const P = this.override && this.override.length === this.V * 3 ? this.override : new Float32Array(this.V * 3);
    P.set(this.neutral);
    this.rigShapes.forEach((s, k) => {
      const a = w[k];
      if (!a) return;
      const { ids, deltas } = s;
      for (let j = 0; j < ids.length; j++) {
        const i = ids[j] * 3;
        P[i] += a * deltas[j * 3];
        P[i + 1] += a * deltas[j * 3 + 1];
        P[i + 2] += a * deltas[j * 3 + 2];
      }
    });
    this.override = P;
    this.dirtyGeometry = true;
  }

  /** Whether the drawn positions are a rig's (setPositions), not the blend's. */
  get posed(): boolean {
    return this.override !== null;
  }

  setGaze(yawDeg: number, pitchDeg: number): void {
    this.gaze = [yawDeg, pitchDeg];
    this.dirtyGeometry = true;
  }

  setPose(rotationDeg: number[], translation: number[]): void {
    this.pose = { rotation: rotationDeg, translation };
    this.dirtyGeometry = true;
  }

  requestRender(): void {
    this.dirty = true;
  }

  private blend(): void {
    const { E, V } = this;
    const out = this.blended;
    out.fill(0);
    if (this.override) out.set(this.override);
    for (let e = 0; e < E && !this.override; e++) {
      const P = this.positions[e];
      if (this.global) {
        const w = this.global[e];
        if (w === 0) continue;
        for (let i = 0; i < V * 3; i++) out[i] += w * P[i];
      } else {
        const row = e * V;
        const W = this.weights;
        for (let v = 0; v < V; v++) {
          const w = W[row + v];
          if (w === 0) continue;
          const i = v * 3;
          out[i] += w * P[i];
          out[i + 1] += w * P[i + 1];
          out[i + 2] += w * P[i + 2];
        }
      }
    }
    if (this.gaze[0] !== 0 || this.gaze[1] !== 0) {
      // Eyeballs turn about their centres (facesynth.expression.gaze_vertices).
      const m = new THREE.Matrix4()
        .makeRotationY(THREE.MathUtils.degToRad(this.gaze[0]))
        .multiply(new THREE.Matrix4().makeRotationX(-THREE.MathUtils.degToRad(this.gaze[1])));
      const p = new THREE.Vector3();
      for (const ids of this.eyes) {
        const c = new THREE.Vector3();
        for (const v of ids) c.add(p.set(out[v * 3], out[v * 3 + 1], out[v * 3 + 2]));
        c.divideScalar(ids.length);
        for (const v of ids) {
          p.set(out[v * 3], out[v * 3 + 1], out[v * 3 + 2]).sub(c).applyMatrix4(m).add(c);
          out[v * 3] = p.x;
          out[v * 3 + 1] = p.y;
          out[v * 3 + 2] = p.z;
        }
      }
    }
    const pos = this.posAttr!.array as Float32Array;
    const split = this.split;
    for (let r = 0; r < split.length; r++) {
      const i = split[r] * 3;
      pos[r * 3] = out[i];
      pos[r * 3 + 1] = out[i + 1];
      pos[r * 3 + 2] = out[i + 2];
    }
    this.posAttr!.needsUpdate = true;
    if (this.faceMesh) this.faceMesh.geometry.boundingSphere = null;
    // Head pose about the face's centre: yaw (y), pitch (-x), roll (z), then translation.
    const [yaw, pitch, roll] = this.pose.rotation.map((d) => THREE.MathUtils.degToRad(d));
    const R = new THREE.Matrix4()
      .makeRotationY(yaw)
      .multiply(new THREE.Matrix4().makeRotationX(-pitch))
      .multiply(new THREE.Matrix4().makeRotationZ(roll));
    const t = this.pose.translation;
    this.head.matrix
      .makeTranslation(this.centre.x + t[0], this.centre.y + t[1], this.centre.z + t[2])
      .multiply(R)
      .multiply(new THREE.Matrix4().makeTranslation(-this.centre.x, -this.centre.y, -this.centre.z));
    this.head.matrixWorldNeedsUpdate = true;
  }

  /** The point under a pixel of the canvas on the face, as a point of the neutral mesh (for the
   * brush, which works on the neutral's positions), or null. */
  pick(clientX: number, clientY: number): { neutral: THREE.Vector3; world: THREE.Vector3; normal: THREE.Vector3 } | null {
    if (!this.faceMesh) return null;
    const rect = this.canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(ndc, this.camera);
    this.scene.updateMatrixWorld();
    const hit = ray.intersectObject(this.faceMesh, false)[0];
    if (!hit || !hit.face) return null;
    const local = this.faceMesh.worldToLocal(hit.point.clone());
    const pos = this.posAttr!.array as Float32Array;
    const corner = (r: number) => new THREE.Vector3(pos[r * 3], pos[r * 3 + 1], pos[r * 3 + 2]);
    const { a, b, c } = hit.face;
    const bary = new THREE.Vector3();
    THREE.Triangle.getBarycoord(local, corner(a), corner(b), corner(c), bary);
    const neutral = new THREE.Vector3();
    [a, b, c].forEach((r, i) => {
      const v = this.split[r] * 3;
      const w = [bary.x, bary.y, bary.z][i];
      neutral.x += w * this.neutral[v];
      neutral.y += w * this.neutral[v + 1];
      neutral.z += w * this.neutral[v + 2];
    });
    const normal = hit.face.normal.clone().transformDirection(this.faceMesh.matrixWorld);
    return { neutral, world: hit.point.clone(), normal };
  }

  showBrush(at: { world: THREE.Vector3; normal: THREE.Vector3 } | null, radius: number): void {
    this.brushCursor.visible = at !== null;
    if (at) {
      this.brushCursor.position.copy(at.world).addScaledVector(at.normal, 0.05);
      this.brushCursor.lookAt(at.world.clone().add(at.normal));
      this.brushCursor.scale.setScalar(radius);
    }
    this.dirty = true;
  }

  private resize(): void {
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    if (w === 0 || h === 0) return;
    const k = this.resolution * Math.min(window.devicePixelRatio || 1, 2);
    this.renderer.setPixelRatio(k);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  start(): void {
    if (this.running) return;
    this.running = true;
    const loop = (now: number) => {
      if (!this.running) return;
      this.onBeforeFrame?.(now);
      if (this.dirty || this.dirtyGeometry || this.continuous) {
        const t0 = performance.now();
        if (this.dirtyGeometry && this.geometry) this.blend();
        this.updateViewWeights();
        this.renderer.render(this.scene, this.camera);
        this.dirty = this.dirtyGeometry = false;
        this.frames.push({ t: now, work: performance.now() - t0 });
        if (this.frames.length > 2000) this.frames.splice(0, 1000);
        this.adapt(now);
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  stop(): void {
    this.running = false;
  }

  /** Adaptive detail: while consecutive frames take longer than one display refresh, draw a
   * lighter level of detail, then fewer pixels, then the lightest level, then fewer pixels still
   * (down to about a tenth); 300 ms after the last change, draw once at full detail and
   * resolution. */
  private adapt(now: number): void {
    const dt = now - this.lastFrame;
    this.lastFrame = now;
    if (dt < 500) {
      // Aim at one frame per display refresh (16.7 ms at 60 Hz), so that a slow frame now and
      // then still stays within two (33 ms). Down after 4 slow frames, up only after 60 fast
      // ones: every resolution change reallocates the drawing buffer, itself a slow frame.
      this.slow.push(dt);
      const sorted = [...this.slow].sort((a, b) => a - b);
      const median = sorted[sorted.length >> 1];
      if (this.slow.length >= 4 && median > 20) {
        this.slow = [];
        if (this.detail === 0) this.setDetail(1, this.resolution);
        else if (this.detail === 1 && this.resolution > 0.55) this.setDetail(1, this.resolution * 0.8);
        else if (this.detail === 1) this.setDetail(2, this.resolution);
        else this.setDetail(2, Math.max(0.3, this.resolution * 0.8));
      } else if (this.slow.length >= 60) {
        this.slow = [];
        if (median < 17.5 && this.resolution < 1) this.setDetail(this.detail, Math.min(1, this.resolution / 0.9));
      }
    }
    window.clearTimeout(this.stillTimer);
    if ((this.resolution < 1 || this.detail > 0) && !this.continuous)
      this.stillTimer = window.setTimeout(() => {
        this.slow = [];
        this.setDetail(0, 1);
      }, 300);
  }

  setDetail(level: number, resolution: number): void {
    if (level !== this.detail)
      for (const m of this.meshes) m.geometry.setIndex((m.userData.levels as THREE.BufferAttribute[])[level]);
    this.detail = level;
    if (Math.abs(resolution - this.resolution) > 0.01) {
      this.resolution = resolution;
      this.resize();
    }
    this.dirty = true;
  }

  /** Attach the canvas to ``parent`` (the design and timeline views share one renderer). */
  mount(parent: HTMLElement): void {
    if (this.canvas.parentElement !== parent) parent.prepend(this.canvas);
    this.resize();
    this.dirty = true;
  }
}

let shared: BlendRenderer | null = null;
export function sharedRenderer(): BlendRenderer {
  shared ??= new BlendRenderer();
  return shared;
}
