// A 3D view of the generic template for choosing which vertex a mark belongs to: click the
// surface and the nearest vertex of the triangle hit is selected.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { f32, getJSON, u32 } from "./api";

export interface TemplateGeometry {
  n_vertices: number;
  positions: string;
  index: string;
  landmarks: Record<string, { labels: string[]; vertices: number[] }>;
  polylines: Record<string, number[]>;
  face_vertices: number;
}

export class VertexPicker {
  readonly renderer: THREE.WebGLRenderer;
  readonly scene = new THREE.Scene();
  readonly camera = new THREE.PerspectiveCamera(30, 1, 1, 1000);
  readonly controls: OrbitControls;
  positions: Float32Array<ArrayBuffer> = new Float32Array(0);
  private mesh: THREE.Mesh | null = null;
  private marker = new THREE.Mesh(new THREE.SphereGeometry(0.35, 12, 8), new THREE.MeshBasicMaterial({ color: 0xff5252 }));
  private marked = new THREE.Points(
    new THREE.BufferGeometry(),
    new THREE.PointsMaterial({ color: 0x43d17a, size: 4, sizeAttenuation: false }),
  );
  geometry: TemplateGeometry | null = null;

  constructor(
    readonly parent: HTMLElement,
    private onPick: (vertex: number) => void,
  ) {
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setClearColor(0x15171a);
    parent.append(this.renderer.domElement);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener("change", () => this.render());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444455, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.2);
    sun.position.set(20, 30, 60);
    this.scene.add(sun, this.marker, this.marked);
    this.marker.visible = false;
    new ResizeObserver(() => this.resize()).observe(parent);
    let down: [number, number] = [0, 0];
    this.renderer.domElement.addEventListener("pointerdown", (e) => (down = [e.clientX, e.clientY]));
    this.renderer.domElement.addEventListener("pointerup", (e) => {
      if (Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 3) this.pickAt(e.clientX, e.clientY);
    });
  }

  async load(): Promise<TemplateGeometry> {
    if (this.geometry) return this.geometry;
    const g = await getJSON<TemplateGeometry>("/api/template/geometry");
    this.geometry = g;
    this.positions = f32(g.positions);
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(this.positions, 3));
    geo.setIndex(new THREE.BufferAttribute(u32(g.index), 1));
    geo.computeVertexNormals();
    this.mesh = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color: 0xc8a896, roughness: 0.8 }));
    this.scene.add(this.mesh);
    geo.computeBoundingBox();
    const c = new THREE.Vector3();
    geo.boundingBox!.getCenter(c);
    c.y += 3;
    this.camera.position.set(c.x, c.y, c.z + 48);
    this.controls.target.set(c.x, c.y, c.z);
    this.controls.update();
    this.render();
    return g;
  }

  private pickAt(clientX: number, clientY: number): void {
    if (!this.mesh) return;
    const r = this.renderer.domElement.getBoundingClientRect();
    const ray = new THREE.Raycaster();
    ray.setFromCamera(new THREE.Vector2(((clientX - r.left) / r.width) * 2 - 1, -((clientY - r.top) / r.height) * 2 + 1), this.camera);
    const hit = ray.intersectObject(this.mesh)[0];
    if (!hit?.face) return;
    let best = hit.face.a;
    let bestD = Infinity;
    for (const v of [hit.face.a, hit.face.b, hit.face.c]) {
      const d = hit.point.distanceTo(new THREE.Vector3().fromArray(this.positions, v * 3));
      if (d < bestD) [best, bestD] = [v, d];
    }
    this.onPick(best);
  }

  select(vertex: number): void {
    this.marker.visible = vertex >= 0;
    if (vertex >= 0) this.marker.position.fromArray(this.positions, vertex * 3);
    this.render();
  }

  setMarked(vertices: number[]): void {
    const pts = new Float32Array(vertices.length * 3);
    vertices.forEach((v, i) => pts.set(this.positions.subarray(v * 3, v * 3 + 3), i * 3));
    this.marked.geometry.setAttribute("position", new THREE.BufferAttribute(pts, 3));
    this.render();
  }

  private resize(): void {
    const w = this.parent.clientWidth;
    const h = this.parent.clientHeight;
    if (!w || !h) return;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render(): void {
    this.renderer.render(this.scene, this.camera);
  }
}
