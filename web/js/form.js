// The run form of one exercise: one labelled control per field it lets the student change.
import { engineJson } from "./format.js";
import { checkValue, describeLimits, getKey } from "./fields.js";

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "text") node.textContent = v;
    else node.setAttribute(k, v === true ? "" : v);
  }
  node.append(...children.filter((c) => c !== null && c !== undefined));
  return node;
}

function textInput(id, value, describedBy) {
  return el("input", {
    id,
    type: "text",
    inputmode: "text",
    autocomplete: "off",
    autocapitalize: "off",
    spellcheck: "false",
    value: typeof value === "number" ? engineJson(value) : String(value ?? ""),
    "aria-describedby": describedBy,
  });
}

// One field: its control(s), help (key, unit, default, range, the engine's description) and
// the place its refusal is shown.
class Field {
  constructor(spec, start) {
    this.spec = spec;
    const id = `f-${spec.key.replace(/\W/g, "-")}`;
    const helpId = `${id}-help`;
    const errorId = `${id}-error`;
    const described = `${helpId} ${errorId}`;
    const unit = spec.unit && spec.kind !== "choice" ? ` (${spec.unit})` : "";
    this.error = el("p", { class: "error", id: errorId, "aria-live": "polite" });
    const help = el(
      "p",
      { class: "help", id: helpId },
      el("code", { text: spec.key }),
      ` ${describeLimits(spec)}.`,
      spec.note ? ` ${spec.note[0].toUpperCase()}${spec.note.slice(1)}.` : "",
      el("br"),
      el("span", { class: "description", text: spec.help }),
      spec.source ? el("br") : null,
      spec.source ? el("span", { class: "source", text: `Range: ${spec.source}.` }) : null,
    );
    this.root = el("div", { class: "field", "data-key": spec.key });
    if (spec.kind === "vector") {
      this.inputs = spec.components.map((name, i) => {
        const input = textInput(`${id}-${i}`, start?.[i], described);
        return { name, input };
      });
      const row = el(
        "div",
        { class: "components" },
        ...this.inputs.map(({ name, input }) =>
          el("label", { for: input.id }, el("span", { text: name }), input),
        ),
      );
      this.root.append(
        el("fieldset", {}, el("legend", { text: `${spec.label}${unit}` }), row, help, this.error),
      );
    } else if (spec.kind === "choice") {
      this.input = el(
        "select",
        { id, "aria-describedby": described },
        ...spec.choices.map((c) => el("option", { value: c, text: c, selected: c === start })),
      );
      this.root.append(el("label", { for: id, text: spec.label }), this.input, help, this.error);
    } else if (spec.kind === "boolean") {
      this.input = el("input", {
        id,
        type: "checkbox",
        checked: Boolean(start),
        "aria-describedby": described,
      });
      this.root.append(
        el("label", { for: id, class: "check" }, this.input, ` ${spec.label}`),
        help,
        this.error,
      );
    } else {
      this.input = textInput(id, start, described);
      this.root.append(
        el("label", { for: id, text: `${spec.label}${unit}` }),
        this.input,
        help,
        this.error,
      );
    }
    for (const input of this.controls()) {
      input.addEventListener("input", () => this.check());
      input.addEventListener("change", () => this.check());
    }
  }

  controls() {
    return this.inputs ? this.inputs.map((c) => c.input) : [this.input];
  }

  raw() {
    if (this.inputs) return this.inputs.map((c) => c.input.value);
    return this.spec.kind === "boolean" ? this.input.checked : this.input.value;
  }

  set(value) {
    if (this.inputs) this.inputs.forEach((c, i) => (c.input.value = engineJson(value[i])));
    else if (this.spec.kind === "boolean") this.input.checked = Boolean(value);
    else this.input.value = typeof value === "number" ? engineJson(value) : value;
    return this.check();
  }

  // Checks the value now; shows (or clears) the refusal on the spot.
  check() {
    const result = checkValue(this.spec, this.raw());
    this.show(result.message, result.component);
    return result;
  }

  // Shows a refusal; of a vector, only the named component is marked (all when none is named).
  show(message, component) {
    this.error.textContent = message ? `${this.spec.key}: ${message}` : "";
    this.root.classList.toggle("invalid", Boolean(message));
    this.controls().forEach((input, i) => {
      const bad = Boolean(message) && (component === undefined || component === i);
      input.setAttribute("aria-invalid", String(bad));
    });
  }
}

export class RunForm {
  // specs: from fieldSpec; preset: the exercise's scene, whose values come before the defaults.
  constructor(container, specs, preset) {
    this.preset = preset;
    this.fields = specs.map((spec) => {
      const fromPreset = getKey(preset, spec.key);
      return new Field(spec, fromPreset !== undefined ? fromPreset : spec.default);
    });
    container.replaceChildren(...this.fields.map((f) => f.root));
  }

  field(key) {
    return this.fields.find((f) => f.spec.key === key);
  }

  // {values: {key: value}, bad: [Field]} with every refusal shown.
  read() {
    const values = {};
    const bad = [];
    for (const f of this.fields) {
      const { value, message } = f.check();
      values[f.spec.key] = value;
      if (message) bad.push(f);
    }
    return { values, bad };
  }

  reset() {
    for (const f of this.fields) {
      const fromPreset = getKey(this.preset, f.spec.key);
      f.set(fromPreset !== undefined ? fromPreset : f.spec.default);
    }
  }

  // The server's refusals: shown at their fields; those of other keys are handed back.
  showServerErrors(errors) {
    const elsewhere = [];
    for (const e of errors) {
      const f = this.field(e.field);
      if (f) f.show(e.message);
      else elsewhere.push(e);
    }
    return elsewhere;
  }
}

export { el };
