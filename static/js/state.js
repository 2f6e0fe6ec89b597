// What the dashboard modules share: the state, the plot board, and the hook for the tests.
import { $ } from './util.js';
import { PlotBoard } from './plots.js';

export const S = {
  presets: [],
  presetName: null,
  presetSpec: null,
  spec: null,
  structure: '',
  run: null,          // the run on screen (single-run or ensemble view)
  compare: null,      // runs in the overlay view
  ws: null,
  history: [],
  total: 0,
  selected: new Set(),
  submittedId: null,
};

export const big = localStorage.getItem('backstep.big') === '1';
document.body.classList.toggle('big', big);
document.documentElement.classList.toggle('big', big);
export const board = new PlotBoard($('#plots'), { big });

// Exposed for the browser tests and for curious students in the devtools console.
window.__backstep = {
  state: S,
  board,
  stats: () => board.stats(),
  ghost: () => board.ghostStats(),
  redraws: () => board.redraws,
  bench: (frames) => board.bench(frames),
  ready: false,
};
