// The run history (GET /api/jobs, polled while some job has not ended), the selection of
// runs to overlay, and the overlay view itself.
import { h, button, $, badge } from './util.js';
import { api, isFinal, kindUnknown } from './api.js';
import { color } from './plots.js';
import { renderCompareTable, renderHistory } from './tables.js';
import { S, board } from './state.js';
import { compareHash } from './routing.js';
import { closeStream } from './stream.js';
import { newRun, setTraj, progress, renderPicker, setRunHeader } from './run.js';

export async function loadHistory() {
  try {
    const res = await api.jobs(S.historyLimit || 50, 0);
    S.history = res.jobs || [];
    S.total = res.total ?? S.history.length;
  } catch (e) {
    $('#history-body').replaceChildren(h('p', { class: 'muted' }, `Could not load the run history: ${e.message}`));
    return;
  }
  renderHistoryBox();
  // Sweeps, tuning and convergence runs look alike in a listing: ask for each such job once.
  const unknown = S.history.filter(kindUnknown);
  if (unknown.length) Promise.all(unknown.map((j) => api.job(j.id).catch(() => null))).then(renderHistoryBox);
  if (S.run) setRunHeader(S.run);
  clearTimeout(S.historyTimer);
  if (S.history.some((j) => !isFinal(j.status))) S.historyTimer = setTimeout(loadHistory, 3000);
}

function renderHistoryBox() {
  for (const id of [...S.selected]) if (!S.history.some((j) => j.id === id)) S.selected.delete(id);
  const onToggle = (id, on) => { if (on) S.selected.add(id); else S.selected.delete(id); updateCompareButton(); };
  // The same table from one reload to the next: only changed rows are new.
  const body = $('#history-body');
  const table = renderHistory(S.history, S.selected, onToggle, S.run?.id);
  const more = S.total > S.history.length
    && button('btn', { onclick: () => { S.historyLimit = (S.historyLimit || 50) + 50; loadHistory(); } }, `Show more (${S.total - S.history.length} older)`);
  if (body.firstChild !== table) body.replaceChildren(table);
  while (body.childNodes.length > 1) body.lastChild.remove();
  if (more) body.append(more);
  $('#history-count').textContent = `${S.history.length}${S.total > S.history.length ? ` of ${S.total}` : ''}`;
  updateCompareButton();
}

function updateCompareButton() {
  const btn = $('#compare-btn');
  btn.disabled = S.selected.size < 2;
  btn.textContent = `Overlay selected (${S.selected.size})`;
}

export const overlaySelected = () => { location.hash = compareHash([...S.selected]); };

export async function openCompare(ids) {
  closeStream();
  document.body.dataset.view = 'compare';
  S.run = null;
  renderPicker(null);
  $('#banner').hidden = true;
  $('#run-title').textContent = `Comparing ${ids.length} runs`;
  $('#run-actions').replaceChildren(h('a', { class: 'btn', href: compareHash(ids) }, 'Link to this comparison'));
  $('#status-line').textContent = 'Loading runs…';
  progress(0);
  let runs;
  try {
    runs = await Promise.all(ids.map(async (id) => {
      const [job, tr] = await Promise.all([api.job(id), api.trajectory(id)]);
      return setTraj({ ...newRun(job), final: true }, tr);
    }));
  } catch (e) {
    $('#status-line').textContent = `Could not load the runs: ${e.message}`;
    return;
  }
  S.compare = runs;
  const onePreset = new Set(runs.map((r) => r.job.preset)).size === 1;
  runs.forEach((r, i) => {
    r.color = color(i);
    if (onePreset) r.label = r.label.replace(/^\S+ /, ''); // the preset is in the title already
  });
  if (onePreset) $('#run-title').textContent = `Comparing ${ids.length} runs of ${runs[0].job.preset || 'a custom spec'}`;
  $('#status-line').replaceChildren(...runs.flatMap((r, i) => [h('span', { class: 'swatch', style: `background:${r.color}` }), ` ${r.label} `, badge(r.status), i < runs.length - 1 ? '  ·  ' : '']));
  progress(1, 'done');
  board.setRuns(runs);
  const box = $('#summary');
  box.hidden = false;
  box.replaceChildren(h('h2', null, 'Metrics side by side'), renderCompareTable(runs));
  for (const id of ids) S.selected.add(id);
  renderHistoryBox();
}
