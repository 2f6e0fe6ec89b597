// The overlay view (#/compare/ID,ID,...): the runs' trajectories on the same plots, their
// metrics side by side, and their rows ticked in the history.
import { element, $, badge } from './util.js';
import { api } from './api.js';
import { color } from './plots.js';
import { renderCompareTable } from './tables.js';
import { state, board } from './state.js';
import { compareHash } from './routing.js';
import { closeStream } from './stream.js';
import { renderHistoryBox } from './history.js';
import { newRun, setTraj, progress, renderPicker } from './run.js';

export async function openCompare(ids) {
  closeStream();
  document.body.dataset.view = 'compare';
  state.run = null;
  renderPicker(null);
  $('#banner').hidden = true;
  $('#run-title').textContent = `Comparing ${ids.length} runs`;
  $('#run-actions').replaceChildren(element('a', { class: 'btn', href: compareHash(ids) }, 'Link to this comparison'));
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
  state.compare = runs;
  const onePreset = new Set(runs.map((r) => r.job.preset)).size === 1;
  runs.forEach((r, i) => {
    r.color = color(i);
    if (onePreset) r.label = r.label.replace(/^\S+ /, ''); // the preset is in the title already
  });
  if (onePreset) $('#run-title').textContent = `Comparing ${ids.length} runs of ${runs[0].job.preset || 'a custom spec'}`;
  $('#status-line').replaceChildren(...runs.flatMap((r, i) => [element('span', { class: 'swatch', style: `background:${r.color}` }), ` ${r.label} `, badge(r.status), i < runs.length - 1 ? '  ·  ' : '']));
  progress(1, 'done');
  board.setRuns(runs);
  const box = $('#summary');
  box.hidden = false;
  box.replaceChildren(element('h2', null, 'Metrics side by side'), renderCompareTable(runs));
  for (const id of ids) state.selected.add(id);
  renderHistoryBox();
}
