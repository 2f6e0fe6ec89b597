// The lab's words on the page (SPEC 6.6): what a run changed against its preset ("λ₁ = 12")
// and how it meets its exercise's goal (a passed badge with each check).
import { element, fmt } from './util.js';

const sub = (k) => String(k + 1).replace(/\d/g, (d) => '₀₁₂₃₄₅₆₇₈₉'[d]);
const GREEK = { lambda: 'λ', beta: 'β', gamma: 'γ', sigma: 'σ', theta0: 'θ⁰' };

/** `controller.lambda[0]` as `λ₁`, `sim.t_end` as `t_end`, `controller.kb[1]` as `kb₂`. */
export function fieldName(path) {
  const m = /^(?:[a-z_]+\.)*([a-z_0-9]+)(?:\[(\d+)\])?$/i.exec(path);
  if (!m) return path;
  const base = GREEK[m[1]] || m[1];
  return m[2] != null ? `${base}${sub(Number(m[2]))}` : base;
}

const show = (v) => {
  const text = typeof v === 'number' ? fmt(v, 4) : v == null ? '—' : Array.isArray(v) ? `[${v.map(show).join(', ')}]` : typeof v === 'object' ? '{…}' : String(v);
  return text.length > 24 ? `${text.slice(0, 22)}…` : text;
};

/** The changes of a job in words: `λ₁ = 12, t_end = 20`; '' when it has none or no preset. */
export function changesText(job, max = 3) {
  const list = job?.changes;
  if (!list || !list.length) return '';
  const words = list.slice(0, max).map((c) => `${fieldName(c.path)} = ${show(c.to)}`);
  if (list.length > max) words.push(`+${list.length - max} more`);
  return words.join(', ');
}

/** The changes of a job, each with its old value, for a tooltip. */
export function changesTitle(job) {
  const list = job?.changes;
  if (!list) return '';
  if (!list.length) return `as the preset ${job.changes_against} gives it`;
  return `against ${job.changes_against}: ${list.map((c) => `${c.path}: ${show(c.from)} → ${show(c.to)}`).join('; ')}`;
}

/** A goal in words: `mean output_index < 1.5 · P(barrier crossed) < 0.05 (ensembles of ≥ 20)`. */
export function goalText(goal) {
  const checks = goal.checks.map(checkText).join(' · ');
  return goal.runs > 1 ? `${checks} (ensembles of at least ${goal.runs} runs)` : checks;
}

function checkText(c) {
  const stat = c.stat && c.stat !== 'p' ? `${c.stat} ` : '';
  const bound = c.below != null ? `< ${c.below}` : `> ${c.above}`;
  return `${stat}${c.metric} ${bound}`;
}

/** The grade of a finished run: a badge and each check with the run's value. */
export function gradeBox(grade) {
  if (!grade) return null;
  if (!grade.graded) return element('div', { class: 'grade not-graded', id: 'grade', role: 'status' }, element('span', { class: 'badge' }, 'not graded'), ` ${grade.reason}`);
  return element('div', { class: `grade ${grade.passed ? 'passed' : 'failed'}`, id: 'grade', role: 'status' },
    element('span', { class: `badge ${grade.passed ? 'ok' : 'bad'}` }, grade.passed ? '✔ Goal passed' : '✘ Goal not met'),
    element('ul', { class: 'checks' }, grade.checks.map((c) => element('li', { class: c.ok ? 'ok' : 'bad', dataset: { metric: c.metric } },
      `${c.ok ? '✔' : '✘'} ${checkText(c)}: ${c.value == null ? 'none' : fmt(c.value, 4)}`))));
}

/** What a job's plant is: its preset or closest built-in, and the plant fields it changed. */
export const plantKey = (j) => `${j.changes_against || j.preset || ''}|${(j.changes || []).filter((c) => c.path.startsWith('plant')).map((c) => JSON.stringify(c.to)).join()}`;
