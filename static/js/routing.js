// The URL of each view: #/jobs/ID (or ?job=ID) for a run, #/compare/ID,ID,... for an overlay,
// anything else for a new run. The views themselves are handed in by app.js.
export const jobHash = (id) => `#/jobs/${id}`;
export const compareHash = (ids) => `#/compare/${ids.join(',')}`;

/** The job id the URL names, if any. */
export function routedJob() {
  const m = location.hash.match(/^#\/jobs\/([^/?#]+)/);
  return m ? decodeURIComponent(m[1]) : new URLSearchParams(location.search).get('job');
}

/** Open the view the URL names; views = {job(id), compare(ids), lab(), idle()}. */
export function route(views) {
  if (/^#\/lab(\/|$)/.test(location.hash)) return views.lab();
  const id = routedJob();
  if (id) return views.job(id);
  const c = location.hash.match(/^#\/compare\/([^/?#]+)/);
  if (c) return views.compare(decodeURIComponent(c[1]).split(',').filter(Boolean));
  return views.idle();
}
