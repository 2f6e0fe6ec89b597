// The sweep and tuning forms (SPEC 6.5) in the Study section of the spec form: pick numeric
// fields of the spec (dotted paths with array indexes), their ranges and the points, or the
// parameters, the metric to minimise and its constraints. They edit `spec.sweep` or
// `spec.tune` like any other field, so the raw JSON view, validation and Run follow.
import { element, button, getPath, fmt } from './util.js';

/** Fields a study may not move (the server refuses them: they decide which paths run). */
const REFUSED = /^(ensemble|compare|convergence|sweep|tune)(\.|$)|^noise\.seed$/;

/** The metrics `tune.minimize` and `tune.subject_to` take (src/sim/validate/sweep.rs). */
const TUNE_METRICS = ['output_index', 'control_effort_index', 'ise', 'iae', 'settling_time', 'state_violation_time',
  'state_violation_duration', 'end_time', 'max_blf', 'min_control_gain', 'p_barrier_crossed', 'p_completed',
  'p_diverged', 'p_state_violation', 'p_settled'];

/** Every number of the spec as a path ("controller.lambda.0"), and with `arrays` every array of numbers too. */
export function numericPaths(spec, arrays = true) {
  const out = [];
  const walk = (v, p) => {
    if (REFUSED.test(p)) return;
    if (typeof v === 'number') out.push(p);
    else if (Array.isArray(v)) {
      if (arrays && v.length && v.every((x) => typeof x === 'number')) out.push(p);
      v.forEach((x, i) => walk(x, `${p}.${i}`));
    } else if (v && typeof v === 'object') for (const [k, x] of Object.entries(v)) walk(x, p ? `${p}.${k}` : k);
  };
  walk(spec, '');
  return out;
}

/** A range around a field's current value: [v/2, 2v] on a log scale when v > 0. */
export function rangeAround(spec, path) {
  const cur = getPath(spec, path);
  const v = Array.isArray(cur) ? cur[0] : cur;
  if (typeof v === 'number' && v > 0) return { path, lo: +(v / 2).toPrecision(6), hi: +(v * 2).toPrecision(6), scale: 'log' };
  const c = typeof v === 'number' ? v : 0;
  return { path, lo: c - 1, hi: c + 1, scale: 'linear' };
}

/** The points a sweep asks for: the product of its axes for a grid, `samples` for a Latin hypercube. */
export function pointCount(sweep) {
  if (sweep.mode === 'latin') return sweep.samples || 0;
  return (sweep.axes || []).reduce((n, a) => n * (Array.isArray(a.values) ? a.values.length : a.points || 0), 1);
}

let ids = 0;
const numIn = (path, value, onValue, label, type = 'num') => {
  const el = element('input', { type: 'text', class: `in in-${type}`, value: value ?? '', spellcheck: 'false', autocomplete: 'off',
    inputmode: type === 'int' ? 'numeric' : 'decimal', dataset: { path }, 'aria-label': label, id: `study-${++ids}` });
  el.oninput = () => onValue(el.value);
  return el;
};
const select = (path, options, cur, onPick, label) => {
  const opts = cur != null && !options.includes(cur) ? [cur, ...options] : options;
  const el = element('select', { class: 'in', dataset: { path }, 'aria-label': label }, opts.map((o) => element('option', { value: o, selected: o === cur }, o)));
  el.onchange = () => onPick(el.value);
  return el;
};
const mini = (label, control) => element('label', { class: 'mini' }, element('span', null, label), control);

/**
 * The Study field: `none`, a sweep or a tuning run. `parse(type, text)` reads a number as the
 * form does (bad text is kept, for the server to name); onChange(structural) as the form's.
 */
export function renderStudy(spec, changed, parse) {
  let size = null;
  const onChange = (structural) => { changed(structural); if (!structural && size) size.textContent = studySize(spec); };
  const kind = spec.sweep ? 'sweep' : spec.tune ? 'tune' : 'none';
  const num = (obj, key, type = 'num', drop = false) => (text) => {
    const v = parse(type, text);
    if (v == null && drop) delete obj[key]; else obj[key] = v;
    onChange(false);
  };
  const pick = select('study.kind', ['none', 'sweep', 'tune'], kind, (k) => {
    delete spec.sweep;
    delete spec.tune;
    const first = numericPaths(spec, false).find((p) => p.startsWith('controller.lambda')) || numericPaths(spec, false)[0];
    if (k === 'sweep') spec.sweep = { mode: 'grid', axes: [{ ...rangeAround(spec, first), points: 5 }] };
    if (k === 'tune') spec.tune = { parameters: [rangeAround(spec, first)], minimize: 'output_index', subject_to: [{ metric: 'p_barrier_crossed', max: 0.05 }], budget: 20 };
    onChange(true);
  }, 'study kind');
  const body = kind === 'sweep' ? sweepForm(spec, onChange, num) : kind === 'tune' ? tuneForm(spec, onChange, num) : [];
  const runs = spec.ensemble?.runs;
  const members = kind === 'none' ? null : mini('members per point', numIn('study.members', runs, (text) => {
    const n = parse('int', text);
    if (n == null) delete spec.ensemble; else spec.ensemble = { ...(spec.ensemble || {}), runs: n };
    const same = document.querySelector('#form [data-path="ensemble.runs"]');
    if (same) same.value = text;
    onChange(false);
  }, 'ensemble members per point', 'int'));
  size = kind === 'none' ? null : element('p', { class: 'muted small', id: 'study-size' }, studySize(spec));
  return element('div', { class: 'study', id: 'study' }, element('div', { class: 'study-row' }, mini('study', pick), members), body, size);
}

/** "12 points × 20 members × 2 variants = 480 runs of 5,000 steps". */
function studySize(spec) {
  const members = spec.ensemble?.runs || 1;
  const variants = 1 + (spec.compare?.length || 0);
  const steps = Math.round((spec.sim?.t_end || 0) / (spec.sim?.dt || 1));
  const what = spec.sweep ? `${pointCount(spec.sweep)} points` : `up to ${(spec.tune.budget || 0) + 1} ensembles (budget + the validation)`;
  const runs = (spec.sweep ? pointCount(spec.sweep) : (spec.tune.budget || 0) + 1) * members * variants;
  return `${what} × ${members} member${members > 1 ? 's' : ''} × ${variants} variant${variants > 1 ? 's' : ''} = ${runs.toLocaleString('en')} runs of ${steps.toLocaleString('en')} steps; every point on the same noise paths.`;
}

function sweepForm(spec, onChange, num) {
  const sw = spec.sweep;
  const latin = sw.mode === 'latin';
  const paths = numericPaths(spec);
  const mode = select('sweep.mode', ['grid', 'latin'], sw.mode || 'grid', (m) => {
    sw.mode = m;
    for (const a of sw.axes || []) if (m === 'latin') delete a.points; else if (!Array.isArray(a.values)) a.points ||= 5;
    if (m === 'latin') sw.samples ||= 10; else { delete sw.samples; delete sw.seed; }
    onChange(true);
  }, 'sweep mode');
  const rows = (sw.axes || []).map((a, i) => {
    const at = `sweep.axes[${i}]`;
    const values = Array.isArray(a.values);
    return element('div', { class: 'axis-row' },
      element('span', { class: 'idx' }, `axis ${i + 1}`),
      select(`${at}.path`, paths, a.path, (p) => { const r = rangeAround(spec, p); Object.assign(a, { path: p }); if (!values) Object.assign(a, { lo: r.lo, hi: r.hi, scale: r.scale }); onChange(true); }, `axis ${i + 1} field`),
      values
        ? mini('values', numIn(`${at}.values`, a.values.map((v) => JSON.stringify(v)).join(', '), (text) => {
          try { a.values = JSON.parse(`[${text}]`); } catch { a.values = text.split(','); }
          onChange(false);
        }, `axis ${i + 1} values`, 'list'))
        : [mini('lo', numIn(`${at}.lo`, a.lo, num(a, 'lo'), `axis ${i + 1} lo`)),
          mini('hi', numIn(`${at}.hi`, a.hi, num(a, 'hi'), `axis ${i + 1} hi`)),
          latin ? null : mini('points', numIn(`${at}.points`, a.points, num(a, 'points', 'int'), `axis ${i + 1} points`, 'int')),
          mini('scale', select(`${at}.scale`, ['linear', 'log'], a.scale || 'linear', (s) => { a.scale = s; onChange(false); }, `axis ${i + 1} scale`))],
      button('small', { title: 'Remove this axis', 'aria-label': `remove axis ${i + 1}`, disabled: sw.axes.length < 2, onclick: () => { sw.axes.splice(i, 1); onChange(true); } }, '×'),
    );
  });
  const used = new Set((sw.axes || []).map((a) => a.path));
  const add = button('small', { id: 'add-axis', disabled: (sw.axes || []).length >= 4, onclick: () => {
    const free = (x) => ![...used].some((u) => x === u || x.startsWith(`${u}.`) || u.startsWith(`${x}.`));
    const p = paths.find((x) => free(x) && x.startsWith('controller.')) || paths.find(free) || paths[0];
    sw.axes.push(latin ? rangeAround(spec, p) : { ...rangeAround(spec, p), points: 3 });
    onChange(true);
  } }, '+ axis');
  return [element('div', { class: 'study-row' }, mini('mode', mode),
    latin ? [mini('samples', numIn('sweep.samples', sw.samples, num(sw, 'samples', 'int'), 'Latin hypercube samples', 'int')),
      mini('seed', numIn('sweep.seed', sw.seed, num(sw, 'seed', 'int', true), 'Latin hypercube seed', 'int'))] : null),
  element('div', { class: 'axes' }, rows, add),
  element('p', { class: 'muted small' }, latin ? 'A Latin hypercube: each axis range is cut into “samples” strata, one point in each.'
    : 'A grid: every combination of the axes’ points, both ends included; a log axis spaces them evenly in ln.')];
}

function tuneForm(spec, onChange, num) {
  const tu = spec.tune;
  const paths = numericPaths(spec, false);
  const rows = tu.parameters.map((p, i) => {
    const at = `tune.parameters[${i}]`;
    return element('div', { class: 'axis-row' },
      element('span', { class: 'idx' }, `parameter ${i + 1}`),
      select(`${at}.path`, paths, p.path, (x) => { Object.assign(p, rangeAround(spec, x)); onChange(true); }, `parameter ${i + 1} field`),
      mini('lo', numIn(`${at}.lo`, p.lo, num(p, 'lo'), `parameter ${i + 1} lo`)),
      mini('hi', numIn(`${at}.hi`, p.hi, num(p, 'hi'), `parameter ${i + 1} hi`)),
      mini('scale', select(`${at}.scale`, ['linear', 'log'], p.scale || 'linear', (s) => { p.scale = s; onChange(false); }, `parameter ${i + 1} scale`)),
      button('small', { 'aria-label': `remove parameter ${i + 1}`, disabled: tu.parameters.length < 2, onclick: () => { tu.parameters.splice(i, 1); onChange(true); } }, '×'),
    );
  });
  const cons = (tu.subject_to || []).map((c, i) => {
    const at = `tune.subject_to[${i}]`;
    const side = 'min' in c && !('max' in c) ? 'min' : 'max';
    return element('div', { class: 'axis-row' },
      element('span', { class: 'idx' }, 'subject to'),
      select(`${at}.metric`, TUNE_METRICS, c.metric, (m) => { c.metric = m; onChange(false); }, `constraint ${i + 1} metric`),
      select(`${at}.side`, ['max', 'min'], side, (s) => { c[s] = c[side]; delete c[side]; onChange(true); }, `constraint ${i + 1} bound`),
      numIn(`${at}.${side}`, c[side], num(c, side), `constraint ${i + 1} value`),
      button('small', { 'aria-label': `remove constraint ${i + 1}`, onclick: () => { tu.subject_to.splice(i, 1); if (!tu.subject_to.length) delete tu.subject_to; onChange(true); } }, '×'),
    );
  });
  return [element('div', { class: 'study-row' },
    mini('minimise', select('tune.minimize', TUNE_METRICS, tu.minimize, (m) => { tu.minimize = m; onChange(false); }, 'metric to minimise')),
    mini('budget', numIn('tune.budget', tu.budget, num(tu, 'budget', 'int'), 'evaluations budget', 'int')),
    mini('validation seed', numIn('tune.seed', tu.seed, num(tu, 'seed', 'int', true), 'validation seed', 'int'))),
  element('div', { class: 'axes' }, rows,
    button('small', { id: 'add-parameter', disabled: tu.parameters.length >= 6, onclick: () => { tu.parameters.push(rangeAround(spec, paths.find((x) => !tu.parameters.some((q) => q.path === x)) || paths[0])); onChange(true); } }, '+ parameter')),
  element('div', { class: 'axes' }, cons,
    button('small', { id: 'add-constraint', onclick: () => { (tu.subject_to ||= []).push({ metric: 'control_effort_index', max: 500 }); onChange(true); } }, '+ constraint')),
  element('p', { class: 'muted small' }, `Nelder–Mead from the spec's own values (${tu.parameters.map((p) => `${p.path} = ${fmt(getPath(spec, p.path))}`).join(', ')}); every candidate an ensemble on the same paths, the best re-run on fresh paths.`)];
}
