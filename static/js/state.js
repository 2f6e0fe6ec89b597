// What the dashboard's modules share: the one store of the page's state (every field named
// and described here, nothing added elsewhere), the plot board, and the hook for the tests.
import { $ } from './util.js';
import { PlotBoard } from './plots.js';

/**
 * The page's state. Each field has one writer: the module named beside it; the others read.
 */
export const state = {
  /** Who is signed in (GET /api/whoami): `{role, member, workspace}`, or {} (history.js, labpage.js). */
  me: null,
  /** The presets the service offers, `[{name, description}]` (editor.js). */
  presets: [],
  /** The lab exercises among them, by preset name: `{title, task, locked, goal}` (exercise.js). */
  exercises: {},
  /** The preset being edited, or null for a custom spec (editor.js). */
  presetName: null,
  /** That preset's full spec, what the edit is a merge patch against (editor.js). */
  presetSpec: null,
  /** The spec being edited: what the form and the JSON view show (editor.js, form.js). */
  spec: null,
  /** The spec's shape the form was built for (form.js's structureKey), to rebuild on change (editor.js). */
  structure: '',
  /** The run on screen (a single run, an ensemble, a convergence or design study) (run.js). */
  run: null,
  /** The runs of the overlay view, when it is on screen (compare.js). */
  compare: null,
  /** The id of the job this page submitted last, and its job object until the run view opens it (editor.js, run.js). */
  submittedId: null,
  submittedJob: null,
  /** The run history as listed (GET /api/jobs), newest first, and how many jobs there are in all (history.js). */
  history: [],
  total: 0,
  /** How many history rows to ask for ("Show more" adds 50) (history.js). */
  historyLimit: 50,
  /** The ids of the history rows ticked for the overlay (history.js). */
  selected: new Set(),
};

export const big = localStorage.getItem('backstep.big') === '1';
document.body.classList.toggle('big', big);
document.documentElement.classList.toggle('big', big);
/** The run view's charts (plots.js). */
export const board = new PlotBoard($('#plots'), { big });

// Exposed for the browser tests and for curious students in the devtools console.
window.__backstep = {
  state,
  board,
  stats: () => board.stats(),
  ghost: () => board.ghostStats(),
  redraws: () => board.redraws,
  bench: (frames) => board.bench(frames),
  ready: false,
};
