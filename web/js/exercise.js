// An exercise's page: its text (with `code`), what to hand in and how it is graded.
import { el } from "./form.js";
import { $ } from "./state.js";

export function showExercise(ex) {
  $("exercise").hidden = false;
  $("exercise-title").textContent = ex.title;
  $("exercise-text").replaceChildren(...(ex.text || []).map((p) => el("p", {}, ...withCode(p))));
  $("exercise-handin").replaceChildren(...(ex.hand_in || []).map((p) => el("li", { text: p })));
  document.querySelector(".report-link a").href = `report.html?exercise=${encodeURIComponent(ex.id)}`;
  $("exercise-rubric").replaceChildren(rubricTable(ex.rubric || [], ex.grading));
}

// `text` with its `backticked` parts as <code>, as the exercise files write commands and keys.
export function withCode(text) {
  return text.split(/`([^`]+)`/).map((part, i) => (i % 2 ? el("code", { text: part }) : part));
}

function rubricTable(rubric, grading) {
  if (!rubric.length) {
    const checks = grading?.checks || [];
    if (!checks.length) return el("p", { text: "This exercise is not graded." });
    return el(
      "div",
      {},
      el("p", { text: "Not scored in points; the instructor checks that:" }),
      el("ul", {}, ...checks.map((c) => el("li", { text: c }))),
    );
  }
  const rows = rubric.map((r) =>
    el(
      "tr",
      {},
      el("th", { scope: "row", text: r.criterion }),
      el("td", { text: `${r.points[1]} points: ${r.excellent}` }),
      el("td", { text: `${r.points[0]} point${r.points[0] === 1 ? "" : "s"}: ${r.poor}` }),
    ),
  );
  const head = el(
    "tr",
    {},
    el("th", { scope: "col", text: "Criterion" }),
    el("th", { scope: "col", text: "An excellent answer" }),
    el("th", { scope: "col", text: "A poor answer" }),
  );
  const total = rubric.reduce((sum, r) => sum + r.points[1], 0);
  return el(
    "div",
    { class: "table-wrap" },
    el(
      "table",
      { class: "rubric" },
      el("caption", { text: `Each criterion scores 1 to 5 points; ${total} points in all.` }),
      el("thead", {}, head),
      el("tbody", {}, ...rows),
    ),
  );
}
