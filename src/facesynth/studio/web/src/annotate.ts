// Annotate (§2, §5): the photographs of an expression side by side, their marks, the fitted
// mesh over them, the template for choosing vertices, and the build's stages with progress.
import { ApiError, el, f32, followJob, getJSON, guarded, ProjectDoc, sendJSON, toast } from "./api";
import { Mark, PhotoPanel } from "./photo";
import { TemplateGeometry, VertexPicker } from "./picker";

type XY = [number, number];
interface PointDoc {
  vertex: number;
  label?: string;
  use?: string;
  at: Record<string, XY>;
}
interface AnnDoc {
  format: string;
  expression: string;
  images: Record<string, { width: number; height: number; [k: string]: unknown }>;
  points: PointDoc[];
  curves: { polyline: string; at: Record<string, XY[]> }[];
}
interface Flag {
  kind: string;
  image: string;
  confidence: number;
  vertex?: number;
  label?: string;
  guess?: XY | null;
}

const STAGES = ["landmarks", "pose", "fit", "texture"] as const;

export class AnnotateView {
  private expression = "";
  private doc: AnnDoc | null = null;
  private flags: Flag[] = [];
  private panels: PhotoPanel[] = [];
  private selected = -1;
  private mode: "select" | "curve" = "select";
  private draftView = "";
  private picker: VertexPicker | null = null;
  private template: TemplateGeometry | null = null;
  private photos = el("div", { class: "photos" });
  private log = el("div", { class: "log" });
  private progress = el("div", { class: "progress" }, el("div"));
  private table = el("table");
  private exprSelect = el("select", { id: "annotate-expression" });
  private useSelect = el("select", { id: "point-use" }, el("option", { value: "pose" }, "pose"), el("option", { value: "refine" }, "refine"));
  private landmarkSelect = el("select", { id: "landmark-select" });
  private polylineSelect = el("select", { id: "polyline-select" });
  private overlayToggle = el("input", { type: "checkbox", id: "show-overlay", checked: "" });
  private stageButtons: HTMLButtonElement[] = [];
  private curveButton = el("button", { id: "curve-mode" }, "Draw curve");
  busy = false;

  constructor(
    readonly root: HTMLElement,
    private project: () => ProjectDoc,
    private reloadProject: () => Promise<void>,
  ) {
    const pickerBox = el("div", { class: "picker" });
    this.stageButtons = STAGES.map((s) => {
      const b = el("button", { "data-stage": s }, `Run ${s}`);
      b.onclick = () => this.run(s);
      return b;
    });
    const undo = el("button", { id: "undo" }, "Undo");
    undo.onclick = () => this.step("undo");
    const redo = el("button", { id: "redo" }, "Redo");
    redo.onclick = () => this.step("redo");
    const del = el("button", { id: "delete-point" }, "Delete point");
    del.onclick = () => this.deletePoint();
    const finish = el("button", { id: "finish-curve" }, "Finish curve");
    finish.onclick = () => this.finishCurve();
    this.curveButton.onclick = () => this.setMode(this.mode === "curve" ? "select" : "curve");
    const fit = el("button", {}, "Fit photos");
    fit.onclick = () => this.panels.forEach((p) => p.fit());
    this.overlayToggle.onchange = () => this.panels.forEach((p) => ((p.showOverlay = this.overlayToggle.checked), p.draw()));
    this.exprSelect.onchange = () => this.open(this.exprSelect.value);
    this.landmarkSelect.onchange = () => {
      const v = Number(this.landmarkSelect.value);
      if (v >= 0) this.select(v);
    };
    const newName = el("input", { type: "text", id: "upload-expression", placeholder: "expression name", style: "width:140px" });
    const files = el("input", { type: "file", id: "upload-photos", accept: "image/*", multiple: "" });
    const upload = el("button", { id: "upload" }, "Add photos");
    upload.onclick = () => this.upload(newName.value.trim() || this.expression, files);
    const side = el(
      "div",
      { class: "side" },
      el("h3", {}, "Expression"),
      this.exprSelect,
      el("div", { class: "row" }, newName, upload),
      files,
      el("h3", {}, "Stages"),
      el("div", { class: "row" }, ...this.stageButtons),
      el("h3", {}, "Edit"),
      el("div", { class: "row" }, undo, redo, del, fit),
      el("label", { class: "row" }, "New points are ", this.useSelect, " points"),
      el("label", { class: "row" }, this.overlayToggle, "fitted mesh over the photos (person mask in pink)"),
      el("h3", {}, "Curves"),
      el("div", { class: "row" }, this.polylineSelect),
      el("div", { class: "row" }, this.curveButton, finish),
      el(
        "p",
        { class: "dim" },
        "Choose a vertex on the template or in the list, then click a photograph to place its point. Drag points to move them. Wheel zooms, drag pans. Points flagged by the transfer between expressions are red; their dashed circle shows where they were.",
      ),
    );
    const right = el(
      "div",
      { class: "side right" },
      el("h3", {}, "Template"),
      pickerBox,
      el("div", { class: "row" }, "Landmark ", this.landmarkSelect),
      el("h3", {}, "Points"),
      el("div", { class: "points" }, this.table),
    );
    root.append(side, el("div", { class: "centre" }, this.photos, this.progress, this.log), right);
    this.picker = new VertexPicker(pickerBox, (v) => this.select(v));
  }

  async show(): Promise<void> {
    if (!this.template && this.picker) {
      this.template = await this.picker.load();
      const set = this.template.landmarks.ibug68 ?? Object.values(this.template.landmarks)[0];
      this.landmarkSelect.replaceChildren(
        el("option", { value: "-1" }, "(choose)"),
        ...(set ? set.labels.map((l, i) => el("option", { value: String(set.vertices[i]) }, `${l} (v${set.vertices[i]})`)) : []),
      );
      this.polylineSelect.replaceChildren(...Object.keys(this.template.polylines).map((n) => el("option", { value: n }, n)));
    }
    const names = Object.keys(this.project().expressions);
    if (this.exprSelect.options.length !== names.length)
      this.exprSelect.replaceChildren(...names.map((n) => el("option", { value: n }, n)));
    if (!this.expression && names.length) await this.open(names[0]);
  }

  async open(expression: string): Promise<void> {
    this.expression = expression;
    this.exprSelect.value = expression;
    const views = Object.keys(this.project().expressions[expression]?.photos ?? {});
    this.panels = views.map(
      (v) =>
        new PhotoPanel(
          v,
          {
            moved: (m, xy) => this.moveMark(v, m, xy),
            placed: (xy) => this.place(v, xy),
            selected: (vertex) => this.select(vertex),
            curveClick: (xy) => this.curveClick(v, xy),
          },
          () => this.mode,
        ),
    );
    this.photos.replaceChildren(...this.panels.map((p) => p.root));
    await Promise.all(this.panels.map((p) => p.load(`/api/expressions/${expression}/photos/${p.view}`)));
    await this.reload();
  }

  /** Adds photographs to an expression (a new one if the name is new); each is named after its
   * file and checked by the server (size, that it decodes as an image). */
  private async upload(expression: string, input: HTMLInputElement): Promise<void> {
    const chosen = Array.from(input.files ?? []);
    if (!expression || !chosen.length) {
      toast("Choose photographs and an expression name first.", "info");
      return;
    }
    for (const file of chosen) {
      const form = new FormData();
      form.append("file", file, file.name);
      const ok = await guarded(async () => {
        const r = await fetch(`/api/expressions/${encodeURIComponent(expression)}/photos`, { method: "POST", body: form });
        if (!r.ok) throw new Error((await r.json().catch(() => ({}))).error ?? `${r.status}`);
        return true;
      });
      if (!ok) return;
    }
    input.value = "";
    await this.reloadProject();
    const names = Object.keys(this.project().expressions);
    this.exprSelect.replaceChildren(...names.map((n) => el("option", { value: n }, n)));
    await this.open(expression);
  }

  /** Re-reads annotations, transfer flags and overlays from the server. */
  async reload(): Promise<void> {
    const e = this.expression;
    try {
      this.doc = await getJSON<AnnDoc>(`/api/expressions/${e}/annotations`);
    } catch (err) {
      if (!(err instanceof ApiError && err.status === 404)) throw err;
      const images: AnnDoc["images"] = {};
      for (const p of this.panels) images[p.view] = { width: p.width, height: p.height };
      this.doc = { format: "facesynth/annotations@1", expression: e, images, points: [], curves: [] };
    }
    this.doc.curves ??= [];
    this.flags = (await getJSON<{ flagged: Flag[] }>(`/api/expressions/${e}/transfer`)).flagged.filter((f) => f.kind === "point");
    await Promise.all(
      this.panels.map(async (p) => {
        try {
          const o = await getJSON<{ segments: string }>(`/api/expressions/${e}/overlay/${p.view}`);
          p.segments = f32(o.segments);
        } catch {
          p.segments = null; // not fitted yet
        }
        try {
          const m = await getJSON<{ segments: string }>(`/api/expressions/${e}/mask_outline/${p.view}`);
          p.maskSegments = f32(m.segments);
        } catch {
          p.maskSegments = null; // no person mask yet (cut by the texture stage)
        }
      }),
    );
    this.refresh();
  }

  private refresh(): void {
    const doc = this.doc;
    if (!doc) return;
    for (const p of this.panels) {
      p.marks = doc.points
        .map((pt, index): Mark | null =>
          pt.at[p.view] ? { index, vertex: pt.vertex, label: pt.label ?? `v${pt.vertex}`, use: pt.use ?? "pose", xy: [...pt.at[p.view]] as XY } : null,
        )
        .filter((m): m is Mark => m !== null);
      p.flagged = this.flags
        .filter((f) => f.image === p.view && f.vertex !== undefined)
        .map((f) => ({ vertex: f.vertex!, label: f.label ?? "", xy: f.guess ?? null }));
      p.curves = doc.curves.filter((c) => c.at[p.view]).map((c) => ({ polyline: c.polyline, xy: c.at[p.view] }));
      p.draft = this.draftView === p.view ? p.draft : [];
      p.selected = this.selected;
      p.draw();
    }
    const rows = doc.points.map((pt) => {
      const tr = el(
        "tr",
        { "data-vertex": String(pt.vertex) },
        el("td", {}, pt.label ?? ""),
        el("td", {}, `v${pt.vertex}`),
        el("td", {}, pt.use ?? "pose"),
        el("td", {}, `${Object.keys(pt.at).length} views`),
      );
      if (pt.vertex === this.selected) tr.classList.add("sel");
      tr.onclick = () => this.select(pt.vertex);
      return tr;
    });
    for (const f of this.flags) {
      const tr = el(
        "tr",
        { class: "flag", "data-vertex": String(f.vertex ?? -1) },
        el("td", {}, f.label ?? ""),
        el("td", {}, f.vertex !== undefined ? `v${f.vertex}` : ""),
        el("td", {}, "flagged"),
        el("td", {}, `${f.image} ${f.confidence.toFixed(2)}`),
      );
      if (f.vertex === this.selected) tr.classList.add("sel");
      tr.onclick = () => f.vertex !== undefined && this.select(f.vertex);
      rows.push(tr);
    }
    this.table.replaceChildren(...rows);
    this.picker?.setMarked(doc.points.map((p) => p.vertex));
  }

  select(vertex: number): void {
    this.selected = vertex;
    this.picker?.select(vertex);
    this.refresh();
    this.table.querySelector("tr.sel")?.scrollIntoView({ block: "nearest" });
  }

  private setMode(mode: "select" | "curve"): void {
    this.mode = mode;
    this.curveButton.classList.toggle("on", mode === "curve");
    if (mode === "select") {
      this.draftView = "";
      this.panels.forEach((p) => (p.draft = []));
      this.refresh();
    }
  }

  /** Saves the annotations at once (the server keeps the previous version for undo). */
  private async save(): Promise<void> {
    if (!this.doc) return;
    try {
      await sendJSON("PUT", `/api/expressions/${this.expression}/annotations`, this.doc);
    } catch (err) {
      toast(err instanceof Error ? err.message : String(err));
    }
    await this.reload();
  }

  private moveMark(view: string, mark: Mark, xy: XY): void {
    if (!this.doc) return;
    this.doc.points[mark.index].at[view] = [round(xy[0]), round(xy[1])];
    void this.save();
  }

  private place(view: string, xy: XY): void {
    if (!this.doc) return;
    if (this.selected < 0) {
      toast("Choose a vertex first: click the template, a landmark or a point in the list.", "info");
      return;
    }
    const at: XY = [round(xy[0]), round(xy[1])];
    const point = this.doc.points.find((p) => p.vertex === this.selected);
    if (point) point.at[view] = at;
    else {
      const label = this.template?.landmarks.ibug68?.labels[this.template.landmarks.ibug68.vertices.indexOf(this.selected)];
      this.doc.points.push({ vertex: this.selected, label: label ?? `v${this.selected}`, use: this.useSelect.value, at: { [view]: at } });
    }
    void this.save();
  }

  private deletePoint(): void {
    if (!this.doc || this.selected < 0) return;
    this.doc.points = this.doc.points.filter((p) => p.vertex !== this.selected);
    void this.save();
  }

  private curveClick(view: string, xy: XY): void {
    const panel = this.panels.find((p) => p.view === view);
    if (!panel) return;
    if (this.draftView && this.draftView !== view) this.panels.forEach((p) => (p.draft = []));
    this.draftView = view;
    panel.draft.push([round(xy[0]), round(xy[1])]);
    panel.draw();
  }

  private finishCurve(): void {
    const panel = this.panels.find((p) => p.view === this.draftView);
    if (!this.doc || !panel || panel.draft.length < 2) {
      toast("Draw a curve first: at least two clicks in one photograph.", "info");
      return;
    }
    const polyline = this.polylineSelect.value;
    let curve = this.doc.curves.find((c) => c.polyline === polyline);
    if (!curve) {
      curve = { polyline, at: {} };
      this.doc.curves.push(curve);
    }
    curve.at[panel.view] = panel.draft.slice();
    panel.draft = [];
    this.setMode("select");
    void this.save();
  }

  private async step(which: "undo" | "redo"): Promise<void> {
    await guarded(() => sendJSON("POST", `/api/expressions/${this.expression}/annotations/${which}`));
    await this.reload();
  }

  /** Runs the build of this expression up to ``stage`` (stages already up to date are skipped). */
  async run(stage: string): Promise<void> {
    if (this.busy) return;
    const started = await guarded(() =>
      sendJSON<{ job: string }>("POST", "/api/build", { only: [this.expression], until: stage }),
    );
    if (!started) return;
    this.busy = true;
    this.stageButtons.forEach((b) => (b.disabled = true));
    this.progress.classList.add("busy");
    this.log.textContent = "";
    // Progress: the stages this run asks for, each done when the build logs "EXPR/STAGE: ...".
    const wanted = STAGES.slice(0, STAGES.indexOf(stage as (typeof STAGES)[number]) + 1);
    const done = new Set<string>();
    const bar = this.progress.firstChild as HTMLElement;
    bar.style.width = "0%";
    const state = await followJob(started.job, (line) => {
      this.log.textContent += line + "\n";
      this.log.scrollTop = this.log.scrollHeight;
      const m = /^[^/\s]+\/(\w+):/.exec(line);
      if (m && (wanted as readonly string[]).includes(m[1])) {
        done.add(m[1]);
        this.progress.classList.remove("busy");
        bar.style.width = `${Math.round((100 * done.size) / wanted.length)}%`;
      }
    });
    await this.reloadProject();
    await this.reload(); // the refitted wireframe, the marks as the build left them
    this.progress.classList.remove("busy");
    (this.progress.firstChild as HTMLElement).style.width = "100%";
    this.log.textContent += `${state.status} in ${state.seconds} s\n`;
    this.busy = false;
    this.stageButtons.forEach((b) => (b.disabled = false));
  }
}

const round = (x: number): number => Math.round(x * 10) / 10;
