// One photograph with its marks: zoom (wheel), pan (drag on the background or right-drag),
// drag a point to move it, click to place the selected vertex's point, and the fitted mesh drawn
// over it as a wireframe so a misfit shows at once.

export interface Mark {
  index: number; // into the annotations' points
  vertex: number;
  label: string;
  use: string;
  xy: [number, number];
}

export interface PanelHandlers {
  moved(mark: Mark, xy: [number, number]): void;
  placed(xy: [number, number]): void;
  selected(vertex: number): void;
  curveClick(xy: [number, number]): void;
}

/** Stroke (S, 4) segments ``x0, y0, x1, y1`` (image pixels) in one path. */
function strokeSegments(ctx: CanvasRenderingContext2D, s: Float32Array, style: string, width: number): void {
  ctx.strokeStyle = style;
  ctx.lineWidth = width;
  ctx.beginPath();
  for (let i = 0; i < s.length; i += 4) {
    ctx.moveTo(s[i], s[i + 1]);
    ctx.lineTo(s[i + 2], s[i + 3]);
  }
  ctx.stroke();
}

export class PhotoPanel {
  readonly root: HTMLDivElement;
  readonly canvas: HTMLCanvasElement;
  image: HTMLImageElement | null = null;
  marks: Mark[] = [];
  flagged: { vertex: number; label: string; xy: [number, number] | null }[] = [];
  curves: { polyline: string; xy: [number, number][] }[] = [];
  draft: [number, number][] = [];
  segments: Float32Array | null = null;
  /** The outline of the photograph's person mask, (S, 4) pixel segments, when it has one. */
  maskSegments: Float32Array | null = null;
  showOverlay = true;
  selected = -1;
  scale = 1;
  ox = 0;
  oy = 0;
  private drag: { kind: "pan" | "mark"; mark?: Mark; x: number; y: number; moved: boolean } | null = null;

  constructor(
    readonly view: string,
    private handlers: PanelHandlers,
    private mode: () => "select" | "curve",
  ) {
    this.root = document.createElement("div");
    this.root.className = "photo";
    this.root.dataset.view = view;
    this.canvas = document.createElement("canvas");
    const caption = document.createElement("div");
    caption.className = "caption";
    caption.textContent = view;
    this.root.append(this.canvas, caption);
    new ResizeObserver(() => this.resize()).observe(this.root);
    this.canvas.addEventListener("wheel", (e) => this.onWheel(e), { passive: false });
    this.canvas.addEventListener("pointerdown", (e) => this.onDown(e));
    this.canvas.addEventListener("pointermove", (e) => this.onMove(e));
    this.canvas.addEventListener("pointerup", (e) => this.onUp(e));
    this.canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  }

  async load(url: string): Promise<void> {
    const img = new Image();
    img.src = url;
    await img.decode();
    this.image = img;
    this.fit();
  }

  get width(): number {
    return this.image?.naturalWidth ?? 0;
  }

  get height(): number {
    return this.image?.naturalHeight ?? 0;
  }

  /** Zoom so the whole photograph fits. */
  fit(): void {
    if (!this.image) return;
    const w = this.canvas.width;
    const h = this.canvas.height;
    this.scale = Math.min(w / this.width, h / this.height);
    this.ox = (w - this.width * this.scale) / 2;
    this.oy = (h - this.height * this.scale) / 2;
    this.draw();
  }

  private resize(): void {
    const r = this.root.getBoundingClientRect();
    if (r.width === 0) return;
    const first = this.canvas.width === 300 && this.canvas.height === 150;
    this.canvas.width = Math.round(r.width);
    this.canvas.height = Math.round(r.height);
    if (first) this.fit();
    else this.draw();
  }

  toImage(clientX: number, clientY: number): [number, number] {
    const r = this.canvas.getBoundingClientRect();
    return [(clientX - r.left - this.ox) / this.scale, (clientY - r.top - this.oy) / this.scale];
  }

  toScreen(x: number, y: number): [number, number] {
    return [x * this.scale + this.ox, y * this.scale + this.oy];
  }

  private hit(clientX: number, clientY: number): Mark | null {
    const r = this.canvas.getBoundingClientRect();
    const px = clientX - r.left;
    const py = clientY - r.top;
    let best: Mark | null = null;
    let bestD = 9;
    for (const m of this.marks) {
      const [sx, sy] = this.toScreen(m.xy[0], m.xy[1]);
      const d = Math.hypot(sx - px, sy - py);
      if (d < bestD) {
        bestD = d;
        best = m;
      }
    }
    return best;
  }

  private onWheel(e: WheelEvent): void {
    e.preventDefault();
    const r = this.canvas.getBoundingClientRect();
    const px = e.clientX - r.left;
    const py = e.clientY - r.top;
    const k = Math.exp(-e.deltaY * 0.0015);
    this.ox = px - (px - this.ox) * k;
    this.oy = py - (py - this.oy) * k;
    this.scale *= k;
    this.draw();
  }

  private onDown(e: PointerEvent): void {
    this.canvas.setPointerCapture(e.pointerId);
    const mark = e.button === 0 ? this.hit(e.clientX, e.clientY) : null;
    if (mark && this.mode() === "select") {
      this.drag = { kind: "mark", mark, x: e.clientX, y: e.clientY, moved: false };
      this.handlers.selected(mark.vertex);
    } else {
      this.drag = { kind: "pan", x: e.clientX, y: e.clientY, moved: false };
    }
  }

  private onMove(e: PointerEvent): void {
    if (!this.drag) return;
    const dx = e.clientX - this.drag.x;
    const dy = e.clientY - this.drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 2) this.drag.moved = true;
    if (this.drag.kind === "pan") {
      this.ox += dx;
      this.oy += dy;
      this.drag.x = e.clientX;
      this.drag.y = e.clientY;
    } else if (this.drag.mark) {
      this.drag.mark.xy = this.toImage(e.clientX, e.clientY);
    }
    this.draw();
  }

  private onUp(e: PointerEvent): void {
    const drag = this.drag;
    this.drag = null;
    if (!drag) return;
    if (drag.kind === "mark" && drag.mark && drag.moved) {
      this.handlers.moved(drag.mark, this.toImage(e.clientX, e.clientY));
    } else if (drag.kind === "pan" && !drag.moved && e.button === 0) {
      const xy = this.toImage(e.clientX, e.clientY);
      if (xy[0] < 0 || xy[1] < 0 || xy[0] > this.width || xy[1] > this.height) return;
      if (this.mode() === "curve") this.handlers.curveClick(xy);
      else this.handlers.placed(xy);
    }
  }

  draw(): void {
    const ctx = this.canvas.getContext("2d");
    if (!ctx) return;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#111";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.image) return;
    ctx.setTransform(this.scale, 0, 0, this.scale, this.ox, this.oy);
    ctx.imageSmoothingEnabled = this.scale < 2;
    ctx.drawImage(this.image, 0, 0);
    const px = 1 / this.scale;
    if (this.showOverlay && this.segments) strokeSegments(ctx, this.segments, "rgba(80, 230, 255, 0.2)", px);
    if (this.maskSegments) strokeSegments(ctx, this.maskSegments, "rgba(255, 80, 200, 0.9)", 1.5 * px);
    ctx.lineWidth = 2 * px;
    for (const c of [...this.curves, ...(this.draft.length ? [{ polyline: "", xy: this.draft }] : [])]) {
      ctx.strokeStyle = c.polyline ? "#ffd54f" : "#fff";
      ctx.beginPath();
      c.xy.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
      ctx.stroke();
    }
    for (const f of this.flagged) {
      if (!f.xy) continue;
      ctx.strokeStyle = "#ff5252";
      ctx.setLineDash([3 * px, 3 * px]);
      ctx.beginPath();
      ctx.arc(f.xy[0], f.xy[1], 7 * px, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    for (const m of this.marks) {
      const sel = m.vertex === this.selected;
      ctx.fillStyle = m.use === "pose" ? "#43d17a" : "#4fc3f7";
      ctx.beginPath();
      ctx.arc(m.xy[0], m.xy[1], (sel ? 5 : 3) * px, 0, 2 * Math.PI);
      ctx.fill();
      if (sel) {
        ctx.strokeStyle = "#fff";
        ctx.lineWidth = 1.5 * px;
        ctx.beginPath();
        ctx.arc(m.xy[0], m.xy[1], 8 * px, 0, 2 * Math.PI);
        ctx.stroke();
      }
    }
  }
}
