// The idle view's plots: the charts of the form's plant with its bounds and no samples (the
// columns of SPEC 5.2 follow from the plant's order), made while the page is idle and
// redrawn as the form changes; a run of that plant takes them as they are (PlotBoard.reuse).
import { state, board } from './state.js';
import { plantOrder } from './form.js';

let previewTimer = 0;
export function schedulePreview() {
  clearTimeout(previewTimer);
  previewTimer = setTimeout(() => (window.requestIdleCallback || setTimeout)(() => {
    if (state.run || !state.spec || document.body.dataset.view !== 'idle') return;
    const n = plantOrder(state.spec);
    const seq = (p, k) => Array.from({ length: k }, (_, i) => `${p}${i + 1}`);
    const names = ['t', 'yd', ...seq('x', n), ...seq('z', n), ...seq('alpha', n - 1), ...seq('theta', n), 'V', 'v', 'rho', 'u'];
    board.setRuns([{ id: null, label: state.presetName || 'preview', spec: state.spec, names, cols: Object.fromEntries(names.map((k) => [k, []])), samples: 0, final: true }]);
  }), 150);
}
