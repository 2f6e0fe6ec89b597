// The spec form (SPEC 5.1), grouped as the spec is. The spec object is the single source of
// truth; every input carries data-path (e.g. "controller.kb[1]") so server problems can be
// shown beside the field they name. Help texts, defaults and choices are the service's
// (GET /api/constants); labels and units are the form's own.
import { element, button, getPath, setPath, sub, clone } from './util.js';
import { constants, field, defaultsUnder } from './api.js';
import { renderStudy } from './study.js';

/** A new plant of this model: the built-in ones with the service's defaults, custom as eq. (82). */
const newPlant = (model) => (model === 'custom' ? {
  model,
  drift: ['x1^2 + 5*x2 + 0.5*sin(x1^2)', 'x2^2*sin(x2^2) + 3*u + sin(u^2)'],
  diffusion: ['sin(x1)', 'cos(x1*x2)'],
} : model === 'manipulator' ? { model, ...defaultsUnder('plant') } : { model });

/** Arrays sized to the plant order, with the value used when the order grows. */
const PER_STATE = [
  ['constraints.kc', 2.0], ['controller.lambda', 4], ['controller.sigma', 0.01], ['controller.gamma', 0.3],
  ['controller.kb', 1.5], ['controller.theta0', 0], ['sim.x0', 0],
];

export function plantOrder(spec) {
  const p = spec?.plant;
  if (p?.model === 'custom' && Array.isArray(p.drift)) return Math.max(1, p.drift.length);
  if (['example1', 'manipulator'].includes(p?.model)) return 2;
  const kb = spec?.controller?.kb;
  return Array.isArray(kb) && kb.length ? kb.length : 2;
}

/** Cut or grow array `a` to n entries; make(j) gives entry j. */
function fit(a, n, make) {
  a.length = Math.min(a.length, n);
  while (a.length < n) a.push(make(a.length));
}

/** Resize every per-state array (and the networks) to n, keeping what is there. */
export function resizeToOrder(spec, n) {
  for (const [path, dflt] of PER_STATE) {
    const a = getPath(spec, path);
    if (Array.isArray(a)) fit(a, n, (j) => (j ? a[j - 1] : dflt));
  }
  const c = spec.controller;
  if (c && Array.isArray(c.networks)) {
    fit(c.networks, n, (j) => {
      const net = j ? clone(c.networks[j - 1]) : { width: 2.0, grid: { lo: -5, hi: 5, per_axis: 7 } };
      net.inputs = j ? [...Array.from({ length: j + 1 }, (_, i) => `x${i + 1}`), `theta${j}`] : ['x1', 'yd'];
      return net;
    });
  }
  const p = spec.plant;
  if (p?.model === 'custom') {
    // Pure-feedback form: only the last drift may use u. A new state goes in before the last
    // (its drift x_{i+1} links the chain); taking one away keeps the last drift, with u.
    const d = Array.isArray(p.drift) ? p.drift : [];
    while (d.length > Math.max(n, 1)) d.splice(d.length - 2, 1);
    while (d.length < n) d.splice(Math.max(0, d.length - 1), 0, `x${d.length + 1}`);
    p.drift = d;
    if (!Array.isArray(p.diffusion)) p.diffusion = [];
    fit(p.diffusion, n, () => '0');
  }
}

// ---- field descriptors -------------------------------------------------------------------
// type: num | int | text | expr | select | bool | list (comma-separated names)
const entry = (key, label, unit, type = 'num', extra = {}) => ({ key, label, unit, type, ...extra });
/** A select of the values the service allows for this field. */
const choice = (key, label, structural) => entry(key, label, '', 'select', { options: field(key).values || [], structural });

function sections(spec, n) {
  const plant = spec.plant || {};
  const hyst = spec.actuator?.hysteresis || {};
  const fault = spec.actuator ? spec.actuator.fault : null;
  const out = [];
  const perState = ['num', { array: n }]; // a number per state

  const plantFields = [choice('plant.model', 'model', true)];
  if (plant.model === 'manipulator') {
    plantFields.push(entry('plant.mass', 'mass m', 'kg'), entry('plant.length', 'length l', 'm'), entry('plant.gravity', 'gravity g', 'm/s²'), entry('plant.damping', 'damping d', 'N·m·s/rad'));
  } else if (plant.model === 'custom') {
    plantFields.push(
      { key: 'plant.drift', label: 'drift f_i', unit: 'expr', type: 'exprs', count: n, names: (i) => `f${sub(i + 1)}` },
      { key: 'plant.diffusion', label: 'diffusion ψ_i', unit: 'expr', type: 'exprs', count: n, names: (i) => `ψ${sub(i + 1)}` },
      { key: '_order', label: 'order n', unit: '', help: 'Number of states; every per-state array follows', type: 'order', value: n },
    );
  }
  out.push({ id: 'plant', title: 'Plant', fields: plantFields });
  out.push({ id: 'reference', title: 'Reference', fields: [entry('reference.offset', 'offset', 'y units'), { key: 'reference.sines', label: 'sines', unit: '', type: 'sines' }] });
  out.push({ id: 'constraints', title: 'Constraints', fields: [entry('constraints.kc', 'kc', 'state units', ...perState)] });

  const nets = spec.controller?.networks || [];
  const paper = field('controller.beta').default;
  out.push({
    id: 'controller', title: 'Controller',
    fields: [
      choice('controller.law', 'law', true),
      ...(spec.controller?.law === 'pid'
        ? [entry('controller.pid.kp', 'kp', ''), entry('controller.pid.ki', 'ki', '1/s'), entry('controller.pid.kd', 'kd', 's'), entry('controller.pid.tf', 'filter tf', 's'), entry('controller.pid.v_max', 'v_max', 'v units', 'num', { opt: 1 })]
        : [choice('controller.barrier', 'barrier'), entry('controller.adapt', 'adapt θ', '', 'bool')]),
      entry('controller.beta', 'beta β', '', 'num', { presets: [['118/121', paper], ['1 (baseline)', 1]].filter((p) => p[1] != null) }),
      entry('controller.lambda', 'lambda λ', '', ...perState),
      entry('controller.sigma', 'sigma σ', '1/s', ...perState),
      entry('controller.gamma', 'gamma γ', '', ...perState),
      entry('controller.kb', 'kb', 'z units', ...perState),
      entry('controller.theta0', 'theta(0)', '', ...perState),
      ...nets.flatMap((net, j) => [
        { key: `controller.networks[${j}]`, type: 'heading', label: `RBF network ${j + 1} (for θ${sub(j + 1)})` },
        entry(`controller.networks[${j}].inputs`, 'inputs Z', 'signals', 'list'),
        entry(`controller.networks[${j}].width`, 'width η', ''),
        ...(net.grid ? [
          entry(`controller.networks[${j}].grid.lo`, 'grid lo', ''),
          entry(`controller.networks[${j}].grid.hi`, 'grid hi', ''),
          entry(`controller.networks[${j}].grid.per_axis`, 'per axis', 'nodes', 'int'),
        ] : [{ key: `controller.networks[${j}]`, type: 'note', label: 'explicit centres: edit them in the raw JSON view' }]),
      ]),
    ],
  });

  const actFields = [choice('actuator.hysteresis.model', 'hysteresis', true)];
  if (hyst.model !== 'none') {
    actFields.push(entry('actuator.hysteresis.alpha', 'alpha α', ''), entry('actuator.hysteresis.c', 'c', ''), entry('actuator.hysteresis.b1', 'B1', ''), entry('actuator.hysteresis.rho0', 'rho(0)', ''));
  }
  actFields.push({ key: 'actuator.fault', label: 'fault', unit: '', type: 'toggle' });
  if (fault) {
    actFields.push(
      entry('actuator.fault.onset', 'onset t_f', 's'),
      entry('actuator.fault.effectiveness', 'effectiveness κ(t)', 'expr', 'expr'),
      entry('actuator.fault.bias', 'bias ω(t, x)', 'expr', 'expr'),
      entry('actuator.fault.hysteresis_before_onset', 'hysteresis before onset', '', 'bool'),
    );
  }
  out.push({ id: 'actuator', title: 'Actuator', fields: actFields });
  out.push({ id: 'noise', title: 'Noise', fields: [entry('noise.intensity', 'intensity', ''), entry('noise.seed', 'seed', '', 'int'), choice('noise.channels', 'channels')] });
  out.push({
    id: 'sim', title: 'Simulation',
    fields: [
      entry('sim.t_end', 't_end', 's'),
      entry('sim.dt', 'dt', 's'),
      entry('sim.control_dt', 'control_dt', 's', 'num', { opt: 1 }),
      entry('sim.sample_dt', 'sample_dt', 's'),
      entry('sim.x0', 'x(0)', 'state units', ...perState),
      choice('sim.scheme', 'scheme'),
      choice('sim.on_state_violation', 'on state violation'),
      entry('sim.settling_band', 'settling band', 'z₁ units'),
      entry('sim.settling_dwell', 'settling dwell', 's', 'num', { opt: 1 }),
    ],
  });
  out.push({
    id: 'ensemble', title: 'Ensemble',
    fields: [
      { key: 'ensemble', label: 'runs N, seed S', help: `${field('ensemble.runs').description || ''} ${field('ensemble.seed').description || ''} Runs empty: a single run.`, type: 'ensemble' },
      { key: 'compare', label: 'variants', unit: 'merge patch', type: 'variants' },
    ],
  });
  // Empty levels: no study (the whole `convergence` object goes).
  out.push({ id: 'convergence', title: 'Convergence study', fields: [entry('convergence.levels', 'levels L', 'halvings of dt', 'int', { opt: 'convergence' })] });
  // A sweep or a tuning run (SPEC 6.5); its problems land under `sweep` or `tune`.
  out.push({ id: 'study', title: 'Sweep or tuning', fields: [{ key: spec.sweep ? 'sweep' : spec.tune ? 'tune' : 'study', label: 'design study', unit: '', type: 'study',
    help: 'Run the spec at many values of its fields (a grid or a Latin hypercube), or tune fields to minimise a metric under bounds on others.' }] });
  return out;
}

/** The help line of a field: the service's text, and for a choice what the chosen value means. */
function helpOf(f, spec) {
  if (f.help != null) return f.help;
  const info = field(f.key);
  const meaning = f.type === 'select' && info.value_descriptions?.[getPath(spec, f.key)];
  return [info.description, meaning].filter(Boolean).join(' — ');
}

// ---- rendering --------------------------------------------------------------------------

export function parseValue(type, raw) {
  if (type === 'num' || type === 'int') {
    const s = raw.trim();
    if (s === '') return null;
    // Allow simple fractions like 118/121 for beta.
    const frac = s.match(/^(-?[\d.]+(?:e-?\d+)?)\s*\/\s*([\d.]+(?:e-?\d+)?)$/i);
    const v = frac ? Number(frac[1]) / Number(frac[2]) : Number(s);
    return Number.isFinite(v) ? v : s; // keep bad text: the server names the problem
  }
  if (type === 'list') return raw.split(/[\s,]+/).filter(Boolean);
  return raw;
}

const show = (v) => (v == null ? '' : Array.isArray(v) ? v.join(', ') : String(v));

/**
 * Render the form for `spec` into `root`. onChange(structural) is called after each edit;
 * structural edits (model, order, fault on/off, sines) need a re-render.
 */
export function renderForm(root, spec, onChange) {
  const n = plantOrder(spec);
  const open = new Set([...root.querySelectorAll('details.section')].filter((d) => !d.open).map((d) => d.dataset.section));
  root.replaceChildren();
  for (const sec of sections(spec, n)) {
    const det = element('details', { class: 'section', dataset: { section: sec.id }, open: !open.has(sec.id) },
      element('summary', null, element('span', { class: 'sec-title' }, sec.title), element('span', { class: 'sec-help' }, field(sec.id).description || '')));
    for (const f of sec.fields) det.append(renderField({ ...f, help: helpOf(f, spec) }, spec, n, onChange));
    root.append(det);
  }
}

function input(path, type, value, onInput, attrs = {}) {
  const el = element('input', {
    type: 'text', value: show(value), spellcheck: 'false', autocomplete: 'off',
    inputmode: type === 'num' ? 'decimal' : type === 'int' ? 'numeric' : null,
    class: `in in-${type}`, dataset: { path }, placeholder: field(path).default ?? null, ...attrs,
  });
  el.oninput = () => onInput(el);
  return el;
}

let fieldIds = 0;
function fieldShell(f, ...controls) {
  // The label names the field's first control (a select, a checkbox, a single input); array
  // cells and rows carry their own aria-label.
  const first = controls.find((c) => c instanceof Element && c.matches('input, select, textarea') && !c.hasAttribute('aria-label'));
  if (first) first.id ||= `field-${++fieldIds}`;
  return element('div', { class: `field field-${f.type}`, dataset: { field: f.key } },
    element(first ? 'label' : 'span', { class: 'flabel', title: f.help, for: first?.id }, f.label, f.unit ? element('span', { class: 'unit' }, f.unit) : null),
    element('div', { class: 'controls' }, ...controls),
    f.help ? element('div', { class: 'help' }, f.help) : null,
    element('div', { class: 'field-warn', role: 'status' }),
    element('div', { class: 'field-error', role: 'alert' }));
}

function renderField(f, spec, n, onChange) {
  // An optional field left empty is taken out of the spec (its default applies), or with
  // f.opt a path, the object at that path.
  const set = (path, type) => (el) => {
    const v = parseValue(type, el.value);
    const gone = typeof f.opt === 'string' ? f.opt : path;
    const i = gone.lastIndexOf('.');
    if (v == null && f.opt) delete (i < 0 ? spec : getPath(spec, gone.slice(0, i)) || {})[gone.slice(i + 1)]; else setPath(spec, path, v);
    onChange(false);
  };
  switch (f.type) {
    case 'heading': return element('div', { class: 'subhead', dataset: { field: f.key } }, f.label, element('div', { class: 'field-error', role: 'alert' }));
    case 'note': return element('div', { class: 'note' }, f.label);
    case 'study': return fieldShell(f, renderStudy(spec, onChange, parseValue));
    case 'select': {
      const cur = getPath(spec, f.key);
      const opts = [...f.options];
      if (cur != null && !opts.includes(cur)) opts.push(cur);
      const sel = element('select', { class: 'in', dataset: { path: f.key } }, opts.map((o) => element('option', { selected: o === cur }, o)));
      sel.onchange = () => {
        if (f.key === 'plant.model') {
          spec.plant = newPlant(sel.value);
          resizeToOrder(spec, plantOrder(spec));
        } else if (f.key === 'actuator.hysteresis.model') {
          const paper = constants.examples['actuator.hysteresis'];
          spec.actuator.hysteresis = sel.value === paper?.model ? clone(paper) : { model: sel.value };
        } else setPath(spec, f.key, sel.value);
        onChange(!!f.structural);
      };
      return fieldShell(f, sel);
    }
    case 'bool': {
      const cb = element('input', { type: 'checkbox', class: 'in', checked: !!getPath(spec, f.key), dataset: { path: f.key } });
      cb.onchange = () => { setPath(spec, f.key, cb.checked); onChange(false); };
      return fieldShell(f, cb);
    }
    case 'toggle': {
      const on = getPath(spec, f.key) != null;
      const cb = element('input', { type: 'checkbox', class: 'in', checked: on, dataset: { path: f.key } });
      cb.onchange = () => {
        spec.actuator ||= {};
        spec.actuator.fault = cb.checked ? clone(constants.examples['actuator.fault']) : null;
        onChange(true);
      };
      return fieldShell(f, element('label', { class: 'inline' }, cb, on ? ' enabled' : ' off (u = v)'));
    }
    case 'order': {
      const minus = button('small', { disabled: n <= 1, onclick: () => { resizeToOrder(spec, n - 1); onChange(true); } }, '− state');
      const plus = button('small', { disabled: n >= 6, onclick: () => { resizeToOrder(spec, n + 1); onChange(true); } }, '+ state');
      return fieldShell(f, element('span', { class: 'order' }, `n = ${n}`), minus, plus);
    }
    case 'exprs': {
      const arr = getPath(spec, f.key) || [];
      const rows = Array.from({ length: f.count }, (_, i) => element('div', { class: 'expr-row' },
        element('span', { class: 'idx' }, f.names(i)),
        input(`${f.key}[${i}]`, 'expr', arr[i], set(`${f.key}[${i}]`, 'expr'), { class: 'in in-expr' })));
      return fieldShell(f, element('div', { class: 'exprs' }, rows));
    }
    case 'sines': {
      const sines = getPath(spec, f.key) || [];
      const rows = sines.map((s, k) => element('div', { class: 'sine-row' },
        element('span', { class: 'idx' }, `k=${k + 1}`),
        ...[['amplitude', 'a'], ['frequency', 'ω rad/s'], ['phase', 'φ rad']].map(([key, lab]) => element('label', { class: 'mini' },
          element('span', null, lab), input(`${f.key}[${k}].${key}`, 'num', s[key], set(`${f.key}[${k}].${key}`, 'num')))),
        button('small', { title: 'Remove this sine', onclick: () => { sines.splice(k, 1); onChange(true); } }, '×')));
      const add = button('small', { onclick: () => {
        setPath(spec, f.key, [...sines, { amplitude: 0.5, frequency: 1.0, phase: 0.0 }]); onChange(true);
      } }, '+ sine');
      return fieldShell(f, element('div', { class: 'sines' }, rows, add));
    }
    case 'ensemble': {
      const upd = () => {
        const [runs, seed] = els.map((x) => parseValue('int', x.value));
        if (runs == null) delete spec.ensemble; else spec.ensemble = seed == null ? { runs } : { runs, seed };
        onChange(false);
      };
      const els = ['runs', 'seed'].map((k) => input(`ensemble.${k}`, 'int', (spec.ensemble || {})[k], upd, { placeholder: k === 'runs' ? 'none' : 'seed', 'aria-label': `ensemble ${k}` }));
      return fieldShell(f, element('div', { class: 'cells' }, els.map((el, i) => element('label', { class: 'cell' }, element('span', { class: 'idx' }, 'NS'[i]), el))));
    }
    case 'variants': {
      const list = spec.compare || [];
      const set = (v) => { if (v.length) spec.compare = v; else delete spec.compare; onChange(true); };
      const rows = list.map((v, k) => {
        const ta = element('textarea', { class: 'in in-patch', rows: 2, spellcheck: 'false', dataset: { path: `compare[${k}].overrides` }, 'aria-label': `variant ${k + 1} patch` });
        ta.value = JSON.stringify(v.overrides ?? {});
        const msg = element('div', { class: 'patch-error' });
        ta.oninput = () => {
          try { v.overrides = JSON.parse(ta.value); msg.textContent = ''; onChange(false); } catch (err) { msg.textContent = `Not valid JSON yet: ${err.message}`; }
          ta.classList.toggle('invalid', !!msg.textContent);
        };
        return element('div', { class: 'variant' }, element('div', { class: 'expr-row' },
          input(`compare[${k}].name`, 'text', v.name, (el) => { v.name = el.value; onChange(false); }, { 'aria-label': `variant ${k + 1} name` }),
          button('small', { title: 'Remove this variant', onclick: () => set(list.filter((x) => x !== v)) }, '×')), ta, msg);
      });
      return fieldShell(f, element('div', { class: 'variants' }, rows, element('div', null,
        button('small', { onclick: () => set([...list, { name: `variant${list.length + 1}`, overrides: {} }]) }, '+ variant'), ' ',
        button('small', { title: 'This spec against controller.beta = 1 on paired paths', onclick: () => {
          if (!spec.ensemble) spec.ensemble = { runs: 20, seed: 1 };
          set([{ name: 'beta_1', overrides: { controller: { beta: 1 } } }]);
        } }, 'Example: finite-time vs β = 1'))));
    }
    default: {
      if (f.array) {
        const arr = getPath(spec, f.key);
        const cells = Array.from({ length: f.array }, (_, i) => element('label', { class: 'cell' },
          element('span', { class: 'idx' }, `${sub(i + 1)}`),
          input(`${f.key}[${i}]`, f.type, Array.isArray(arr) ? arr[i] : undefined, (el) => {
            let a = getPath(spec, f.key);
            if (!Array.isArray(a)) { a = Array(f.array).fill(null); setPath(spec, f.key, a); }
            a[i] = parseValue(f.type, el.value);
            onChange(false);
          }, { 'aria-label': `${f.label} ${i + 1}` })));
        return fieldShell(f, element('div', { class: 'cells' }, cells));
      }
      const el = input(f.key, f.type, getPath(spec, f.key), set(f.key, f.type), { 'aria-label': f.label, ...(f.opt && { placeholder: f.opt === 1 ? 'default' : 'none' }) });
      const extra = (f.presets || []).map(([lab, v]) => button('small', { title: `Set ${f.label} = ${v}`, onclick: () => { setPath(spec, f.key, v); el.value = String(v); onChange(false); } }, lab));
      return fieldShell(f, el, ...extra);
    }
  }
}

/** Structure fingerprint: when it changes, the form must be rebuilt. */
export function structureKey(spec) {
  const p = spec.plant || {};
  return JSON.stringify([p.model, plantOrder(spec), (spec.reference?.sines || []).length,
    spec.actuator?.fault != null, spec.actuator?.hysteresis?.model,
    (spec.controller?.networks || []).map((nt) => !!nt.grid)]);
}
