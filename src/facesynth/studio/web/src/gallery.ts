// Gallery (§5): every expression rendered by the server; drag one onto the design view or the
// timeline.
import { DRAG_TYPE, el, ProjectDoc } from "./api";

export function expressionCard(name: string, built: string[], small = false): HTMLElement {
  const ready = built.includes("texture");
  const picture = ready
    ? el("img", { src: `/api/expressions/${encodeURIComponent(name)}/thumbnail?size=${small ? 128 : 256}`, alt: name, draggable: "false" })
    : el("div", { class: "ph" }, built.length ? `built to ${built[built.length - 1]}` : "not built");
  const card = el(
    "div",
    { class: "card", draggable: "true", "data-expression": name, title: `drag ${name} onto the design view or the timeline` },
    picture,
    el("div", { class: "name" }, name),
  );
  if (!small) card.append(el("div", { class: "stages" }, built.length ? built.join(" · ") : "no stage built"));
  card.addEventListener("dragstart", (e) => {
    e.dataTransfer?.setData(DRAG_TYPE, name);
    e.dataTransfer?.setData("text/plain", name);
    if (e.dataTransfer) e.dataTransfer.effectAllowed = "copy";
  });
  return card;
}

export function gallery(project: ProjectDoc, small = false): HTMLElement[] {
  const order = Object.keys(project.expressions).sort((a, b) => (a === project.neutral ? -1 : b === project.neutral ? 1 : 0));
  return order.map((n) => expressionCard(n, project.built[n] ?? [], small));
}

/** Makes ``target`` accept dropped expressions. */
export function dropTarget(target: HTMLElement, onDrop: (expression: string, e: DragEvent) => void): void {
  target.addEventListener("dragover", (e) => {
    if (e.dataTransfer?.types.includes(DRAG_TYPE)) {
      e.preventDefault();
      target.classList.add("drop");
    }
  });
  target.addEventListener("dragleave", () => target.classList.remove("drop"));
  target.addEventListener("drop", (e) => {
    target.classList.remove("drop");
    const name = e.dataTransfer?.getData(DRAG_TYPE);
    if (name) {
      e.preventDefault();
      onDrop(name, e);
    }
  });
}
