// backstep dashboard: configure a job, run it, watch it stream, compare runs. This module
// wires the others together: editor (presets, form, Run), validation, run (the run view and
// its stream), history, compare (the overlay view) and routing (a URL per view); the page's
// state is one store, state.js.
import { $ } from './util.js';
import { loadConstants } from './api.js';
import { state, board, big } from './state.js';
import { loadPresets, choosePreset, setSpec, syncJson, onJsonInput, requestBody, runJob } from './editor.js';
import { validateFrom, showGeneral } from './validation.js';
import { openJob, showIdle, drawConv, renderSummaryBox } from './run.js';
import { loadHistory, overlaySelected } from './history.js';
import { openCompare } from './compare.js';
import { route, routedJob } from './routing.js';
import { whenBack, backoff } from './net.js';
import { loadExercises } from './exercise.js';

// The instructor's page is loaded only when it is opened (#/lab): students never fetch it.
let labPage = null;
const openLab = async () => (labPage ||= await import('./labpage.js')).openLab();
const leaving = (open) => (...args) => { labPage?.closeLab(); return open(...args); };
const views = { job: leaving(openJob), compare: leaving(openCompare), idle: leaving(showIdle), lab: openLab };

async function main() {
  validateFrom(requestBody);
  $('#preset').onchange = (ev) => choosePreset(ev.target.value);
  $('#reset').onclick = () => choosePreset(state.presetName);
  $('#json').oninput = onJsonInput;
  $('#json').onblur = syncJson;
  $('#run').onclick = runJob;
  $('#compare-btn').onclick = overlaySelected;
  $('#history-refresh').onclick = loadHistory;
  $('#big').checked = big;
  $('#big').onchange = (ev) => {
    const on = (board.big = ev.target.checked);
    document.body.classList.toggle('big', on);
    document.documentElement.classList.toggle('big', on);
    localStorage.setItem('backstep.big', on ? '1' : '0');
    if (board.runs.length) board.setRuns(board.runs); else if (state.run?.conv) drawConv(state.run);
    if (state.run?.design) renderSummaryBox(state.run);
  };
  const setCfg = (hidden) => {
    document.body.classList.toggle('cfg-hidden', hidden);
    $('#cfg-toggle').textContent = hidden ? 'Show config' : 'Hide config';
    localStorage.setItem('backstep.cfgHidden', hidden ? '1' : '0');
  };
  setCfg(localStorage.getItem('backstep.cfgHidden') === '1');
  $('#cfg-toggle').onclick = () => setCfg(!document.body.classList.contains('cfg-hidden'));
  document.addEventListener('keydown', (ev) => { if ((ev.ctrlKey || ev.metaKey) && ev.key === 'Enter') { ev.preventDefault(); runJob(); } });
  window.addEventListener('hashchange', () => route(views));
  // Back after an outage: the history may have moved on.
  whenBack(() => loadHistory());

  // The page may come up while the server is away or failing (a restart behind a proxy):
  // without the constants it has no presets and no field help, so it asks again until it
  // has them (a read that gets no answer waits for the server by itself, api.js).
  for (let attempt = 0, shown = null; ; attempt++) {
    try {
      await loadConstants();
      shown?.remove();
      break;
    } catch (e) {
      const wait = backoff(attempt);
      shown?.remove();
      shown = showGeneral(`Could not load the service's constants (statuses, presets, field help): ${e.message}. Trying again in ${(wait / 1000).toFixed(1)} s.`);
      await new Promise((r) => { setTimeout(r, wait); });
    }
  }
  loadPresets();
  await loadExercises();
  const pickFirst = async () => {
    const first = state.presets.find((p) => p.name === 'example1') || state.presets[0];
    if (first) await choosePreset(first.name); else setSpec({});
  };
  if (!routedJob()) await pickFirst();
  await loadHistory();
  $('#lab-link').hidden = !['admin', 'instructor'].includes(state.me?.role);
  await route(views);
  // A shared run link on a phone: the plots are below the whole form, so go to them.
  if (routedJob() && matchMedia('(max-width: 1000px)').matches) $('#runbar').scrollIntoView({ block: 'start' });
  if (!state.spec) await pickFirst();
  (window.requestIdleCallback || setTimeout)(() => board.warm());
  window.__backstep.ready = true;
  document.body.dataset.ready = '1';
}

main();
