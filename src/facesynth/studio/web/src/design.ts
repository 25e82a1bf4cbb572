// Design (§4): global sliders, the six regional sliders and the painting brush, on a real-time
// rendering of the blend. Every change is saved on the server, which computes the weights.
import { el, f32, getBytes, getJSON, guarded, ProjectDoc, sendJSON, u32 } from "./api";
import { sharedRenderer } from "./blend";
import { dropTarget, gallery } from "./gallery";

type Mode = "global" | "regional" | "paint" | "rig";

interface Design {
  mode: Mode;
  names: string[];
  global: Record<string, number>;
  regional: Record<string, Record<string, number>>;
  rig: Record<string, number>;
}

interface RigInfo {
  ready: boolean;
  names: string[];
}

const REGION_LABELS: Record<string, string> = {
  forehead_left: "forehead L",
  forehead_right: "forehead R",
  eyes_left: "eyes L",
  eyes_right: "eyes R",
  lower_face_left: "lower face L",
  lower_face_right: "lower face R",
};

export class DesignView {
  readonly renderer = sharedRenderer();
  design: Design | null = null;
  rig: RigInfo = { ready: false, names: [] };
  region = "lower_face_left";
  brush = { expression: "", radius: 1.5, opacity: 0.5, falloff: "smooth" };
  private strip = el("div", { class: "strip" });
  private gl = el("div", { class: "gl", id: "design-gl" });
  private hud = el("div", { class: "hud" });
  private controls = el("div", { class: "side right" });
  private saving = false;
  private pending = false;
  private painting = false;
  private strokeInFlight = false;
  private queued: { x: number; y: number } | null = null;
  strokes = 0;

  constructor(
    readonly root: HTMLElement,
    private project: () => ProjectDoc,
  ) {
    root.append(el("div", { class: "centre" }, this.strip, this.gl), this.controls);
    this.gl.append(this.hud);
    dropTarget(this.gl, (name) => this.dropped(name));
    const c = this.renderer.canvas;
    c.addEventListener("pointerdown", (e) => this.down(e), { capture: true });
    c.addEventListener("pointermove", (e) => this.moveBrush(e));
    c.addEventListener("pointerup", () => this.up());
    c.addEventListener("pointerleave", () => this.renderer.showBrush(null, 1));
  }

  async show(): Promise<void> {
    this.strip.replaceChildren(...gallery(this.project(), true));
    this.renderer.mount(this.gl);
    if (!this.project().subject_ready) {
      this.controls.replaceChildren(el("p", {}, "No subject yet: build the neutral expression (Annotate → Run texture)."));
      return;
    }
    await this.renderer.load();
    this.renderer.onBeforeFrame = (now) => this.updateHud(now);
    this.renderer.start();
    this.design = await getJSON<Design>("/api/design");
    this.rig = await getJSON<RigInfo>("/api/rig");
    if (this.design.mode === "rig" && !this.rig.ready) this.design.mode = "global"; // the rig went stale
    this.brush.expression ||= this.renderer.names.find((n) => n !== this.renderer.geometry!.neutral) ?? this.renderer.names[0];
    this.renderer.setPose([0, 0, 0], [0, 0, 0]);
    this.renderer.setGaze(0, 0);
    this.buildControls();
    await this.fetchWeights();
  }

  hide(): void {
    this.renderer.onBeforeFrame = null;
    this.renderer.setPositions(null); // the rig mode's pose is this view's, not the timeline's
  }

  private buildControls(): void {
    const d = this.design!;
    const neutral = this.renderer.geometry!.neutral;
    const offered: Mode[] = this.rig.ready ? ["global", "regional", "paint", "rig"] : ["global", "regional", "paint"];
    const modes = offered.map((m) => {
      const b = el("button", { "data-mode": m, class: d.mode === m ? "on" : "" }, m);
      b.onclick = () => {
        d.mode = m;
        this.buildControls();
        this.changed();
      };
      return b;
    });
    const parts: HTMLElement[] = [el("h3", {}, "Blend"), el("div", { class: "row" }, ...modes)];
    const others = d.names.filter((n) => n !== neutral);
    const sliders = (weights: Record<string, number>) =>
      others.map((n) => {
        const value = weights[n] ?? 0;
        const out = el("span", {}, value.toFixed(2));
        const input = el("input", { type: "range", min: "-0.5", max: "1.5", step: "0.01", value: String(value), "data-expression": n });
        input.oninput = () => {
          weights[n] = Number(input.value);
          out.textContent = Number(input.value).toFixed(2);
          this.changed();
        };
        return el("label", { class: "slider" }, el("span", {}, n), input, out);
      });
    if (d.mode === "rig") {
      // The person's rig (facesynth rig): ARKit's 52 shapes, each 0..1; the server poses it.
      const rigSliders = this.rig.names.map((n) => {
        const value = d.rig[n] ?? 0;
        const out = el("span", {}, value.toFixed(2));
        const input = el("input", { type: "range", min: "0", max: "1", step: "0.01", value: String(value), "data-arkit": n });
        input.oninput = () => {
          const v = Number(input.value);
          if (v === 0) delete d.rig[n];
          else d.rig[n] = v;
          out.textContent = v.toFixed(2);
          this.changed();
        };
        return el("label", { class: "slider" }, el("span", {}, n), input, out);
      });
      const zero = el("button", { id: "rig-zero" }, "All to 0");
      zero.onclick = () => {
        d.rig = {};
        this.buildControls();
        this.changed();
      };
      parts.push(
        el("p", { class: "dim" }, "The person's rig: ARKit's 52 shapes. The captured expressions' textures come in as the face nears their shapes."),
        el("div", { class: "row" }, zero),
        el("div", { class: "rig-sliders" }, ...rigSliders),
      );
    } else if (d.mode === "global") {
      parts.push(el("p", { class: "dim" }, `The ${neutral} takes what the sliders leave.`), ...sliders(d.global));
    } else if (d.mode === "regional") {
      const regions = Object.keys(REGION_LABELS).map((r) => {
        const b = el("button", { "data-region": r, class: r === this.region ? "on" : "" }, REGION_LABELS[r]);
        b.onclick = () => {
          this.region = r;
          this.buildControls();
        };
        return b;
      });
      d.regional[this.region] ??= {};
      parts.push(el("h3", {}, "Region"), el("div", { class: "row" }, ...regions), ...sliders(d.regional[this.region]));
    } else {
      const swatches = d.names.map((n) => {
        const b = el("button", { "data-brush": n, class: n === this.brush.expression ? "on" : "" }, n);
        b.onclick = () => {
          this.brush.expression = n;
          this.buildControls();
        };
        return b;
      });
      const num = (key: "radius" | "opacity", min: number, max: number, step: number) => {
        const out = el("span", {}, this.brush[key].toFixed(2));
        const input = el("input", { type: "range", min: String(min), max: String(max), step: String(step), value: String(this.brush[key]), id: `brush-${key}` });
        input.oninput = () => {
          this.brush[key] = Number(input.value);
          out.textContent = this.brush[key].toFixed(2);
        };
        return el("label", { class: "slider" }, el("span", {}, key === "radius" ? "radius (cm)" : "opacity"), input, out);
      };
      const falloff = el("select", { id: "brush-falloff" }, ...["smooth", "linear", "constant"].map((f) => el("option", { value: f }, f)));
      falloff.value = this.brush.falloff;
      falloff.onchange = () => (this.brush.falloff = falloff.value);
      const act = (label: string, which: string) => {
        const b = el("button", { "data-paint": which }, label);
        b.onclick = () => this.paintAction(which);
        return b;
      };
      parts.push(
        el("h3", {}, "Brush palette"),
        el("div", { class: "swatches" }, ...swatches),
        num("radius", 0.3, 6, 0.1),
        num("opacity", 0.05, 1, 0.05),
        el("label", { class: "row" }, "falloff ", falloff),
        el("div", { class: "row" }, act("Undo stroke", "undo"), act("Redo", "redo"), act("Clear", "reset")),
        el("p", { class: "dim" }, "Paint with the left button; turn the head with the right button, zoom with the wheel."),
      );
    }
    const undo = el("button", {}, "Undo sliders");
    undo.onclick = () => this.sliderStep("undo");
    const redo = el("button", {}, "Redo sliders");
    redo.onclick = () => this.sliderStep("redo");
    const view = el("button", {}, "Reset view");
    view.onclick = () => this.renderer.resetView();
    const vd = el("input", { type: "checkbox", id: "view-dependent" });
    vd.checked = this.renderer.viewDependent;
    vd.disabled = !this.renderer.hasViewTextures;
    vd.onchange = () => this.renderer.setViewDependent(vd.checked);
    parts.push(
      el("h3", {}, "History and view"),
      el("div", { class: "row" }, undo, redo, view),
      el("label", { class: "row" }, vd, vd.disabled ? "view-dependent textures (needs the photographs)" : "view-dependent textures (§3.3)"),
    );
    this.controls.replaceChildren(...parts);
    this.renderer.controls.mouseButtons.LEFT = d.mode === "paint" ? (null as never) : 0;
  }

  /** Saves the design and fetches its weights; while one save runs, the latest change waits. */
  private changed(): void {
    if (this.saving) {
      this.pending = true;
      return;
    }
    this.saving = true;
    void (async () => {
      await guarded(() => sendJSON("PUT", "/api/design", this.design));
      await this.fetchWeights();
      this.saving = false;
      if (this.pending) {
        this.pending = false;
        this.changed();
      }
    })();
  }

  /** Rig poses fetched (the rig mode), for tests and the HUD. */
  poses = 0;

  async fetchWeights(): Promise<void> {
    const rig = this.design?.mode === "rig";
    const [r, p] = await Promise.all([
      guarded(() => getBytes("/api/design/weights")),
      rig ? guarded(() => getBytes("/api/design/positions")) : Promise.resolve(null),
    ]);
    if (r) this.renderer.setVertexWeights(new Float32Array(r.data));
    if (rig && p) {
      this.renderer.setPositions(new Float32Array(p.data));
      this.poses++;
    } else this.renderer.setPositions(null); // not the rig mode, or its pose could not be had
  }

  private async sliderStep(which: string): Promise<void> {
    await guarded(() => sendJSON("POST", `/api/design/${which}`));
    this.design = await getJSON<Design>("/api/design");
    this.buildControls();
    await this.fetchWeights();
  }

  private async paintAction(which: string): Promise<void> {
    await guarded(() => sendJSON("POST", `/api/design/paint/${which}`));
    await this.fetchWeights();
  }

  private dropped(name: string): void {
    const d = this.design;
    if (!d) return;
    const neutral = this.renderer.geometry!.neutral;
    if (d.mode === "paint") this.brush.expression = name;
    else {
      const target = d.mode === "global" ? d.global : (d.regional[this.region] ??= {});
      for (const k of Object.keys(target)) delete target[k];
      if (name !== neutral) target[name] = 1;
    }
    this.buildControls();
    this.changed();
  }

  private down(e: PointerEvent): void {
    if (this.design?.mode !== "paint" || e.button !== 0) return;
    this.painting = true;
    try {
      this.renderer.canvas.setPointerCapture(e.pointerId);
    } catch {
      /* a synthetic pointer (scripts, tests) cannot be captured; painting works without */
    }
    this.stroke(e.clientX, e.clientY);
  }

  private up(): void {
    this.painting = false;
  }

  private moveBrush(e: PointerEvent): void {
    if (this.design?.mode !== "paint") return;
    const hit = this.renderer.pick(e.clientX, e.clientY);
    this.renderer.showBrush(hit, this.brush.radius);
    if (this.painting) this.stroke(e.clientX, e.clientY);
  }

  /** One dab of the brush where the pointer is; dabs made while one is on its way are merged. */
  private stroke(x: number, y: number): void {
    if (this.strokeInFlight) {
      this.queued = { x, y };
      return;
    }
    const hit = this.renderer.pick(x, y);
    if (!hit) return;
    this.strokeInFlight = true;
    void (async () => {
      const r = await guarded(() =>
        sendJSON<{ indices: string; weights: string; touched: number }>("POST", "/api/design/paint", {
          centre: hit.neutral.toArray(),
          radius: this.brush.radius,
          expression: this.brush.expression,
          opacity: this.brush.opacity,
          falloff: this.brush.falloff,
        }),
      );
      if (r) {
        this.strokes++;
        const idx = u32(r.indices);
        const w = f32(r.weights);
        const { E, V } = this.renderer;
        const W = this.renderer.weights;
        for (let e = 0; e < E; e++) for (let j = 0; j < idx.length; j++) W[e * V + idx[j]] = w[e * idx.length + j];
        this.renderer.setVertexWeights(W);
      }
      this.strokeInFlight = false;
      const q = this.queued;
      this.queued = null;
      if (q && this.painting) this.stroke(q.x, q.y);
    })();
  }

  private hudAt = 0;

  private updateHud(now: number): void {
    // A few times a second: redrawing text every frame costs a software compositor dearly.
    if (now - this.hudAt < 250) return;
    this.hudAt = now;
    const f = this.renderer.frames;
    const recent = f.filter((x) => now - x.t < 1000);
    const work = recent.length ? recent.reduce((s, x) => s + x.work, 0) / recent.length : 0;
    this.hud.textContent = recent.length
      ? `${this.design?.mode ?? ""} · ${recent.length} frames/s · ${work.toFixed(1)} ms/frame`
      : `${this.design?.mode ?? ""} · idle`;
  }
}
