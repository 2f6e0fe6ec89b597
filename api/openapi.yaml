openapi: 3.1.0
info:
  title: backstep
  description: Simulation service for adaptive neural finite-time control of stochastic pure-feedback systems (SPEC 5.4). SPEC x.y is section x.y of docs/SPEC.md in the backstep source tree; the shapes are spelled out in docs/wire.md.
  license:
    name: MIT
  version: 0.1.0
paths:
  /api/admin/gc:
    post:
      tags:
      - operations
      summary: |-
        Delete every job that ended longer ago than `older_than` (never a queued or running
        one), then compact the database. The admin's (with `--auth`).
      operationId: gc
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/GcRequest'
        required: true
      responses:
        '200':
          description: What was deleted, and the database's size before and after
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/GcReport'
        '400':
          description: Malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: 'With --auth: not the admin token'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: Body over 256 KiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: No JSON content type
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: '`older_than` does not parse, with the reason'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/constants:
    get:
      tags:
      - operations
      summary: The statuses, the metrics, the presets, and every spec field's help, default and values.
      operationId: constants
      responses:
        '200':
          description: The constants document
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Constants'
  /api/export/jobs.zip:
    get:
      tags:
      - jobs
      summary: |-
        Every job the caller sees as a zip: `summaries.csv`, and per job (in a folder per
        member with `--auth`) `job.json` (spec, summary, statistics), and `trajectory.csv` for a
        single run, `bands.csv` for an ensemble. Built on a blocking thread into a temporary
        file in the data folder, one export at a time, within `--max-export-bytes`.
      operationId: archive
      responses:
        '200':
          description: The zip archive
          content:
            application/zip:
              schema:
                type: string
        '401':
          description: 'With --auth: no token, or an unknown or expired one'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: The jobs hold more than --max-export-bytes (`export_too_large`)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: Another export is being built (`busy`); see Retry-After
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/export/summaries.csv:
    get:
      tags:
      - jobs
      summary: The history as one CSV of summaries.
      operationId: summaries
      responses:
        '200':
          description: 'Every job the caller sees, newest first, one line each: id, status, preset, owner, times, and the summary''s metrics (SPEC 2.6); text fields quoted and spreadsheet formulas neutralised'
          content:
            text/csv:
              schema:
                type: string
        '401':
          description: 'With --auth: no token, or an unknown or expired one'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/health:
    get:
      tags:
      - operations
      summary: Liveness and load.
      operationId: health
      responses:
        '200':
          description: The service is up
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /api/jobs:
    get:
      tags:
      - jobs
      summary: List jobs, newest first, without their specs.
      operationId: list
      parameters:
      - name: limit
        in: query
        description: At most this many jobs (default 50, at most 1000).
        required: false
        schema:
          type: integer
          format: int32
          minimum: 0
      - name: offset
        in: query
        description: Skip this many of the newest jobs first (default 0).
        required: false
        schema:
          type: integer
          format: int32
          minimum: 0
      responses:
        '200':
          description: A page of jobs and the total
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobList'
        '400':
          description: Malformed query parameters
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
    post:
      tags:
      - jobs
      summary: 'Submit a job: a full spec or a preset with overrides. Answers at once with the queued job.'
      operationId: submit
      requestBody:
        description: A full spec (SPEC 5.1) or {"preset", "overrides"}
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/JobRequest'
        required: true
      responses:
        '202':
          description: Accepted and queued
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '400':
          description: Malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: Body over 256 KiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: No JSON content type
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: Invalid spec (`invalid_spec`) or over a limit (`limit_exceeded`), every problem with its field path
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '429':
          description: Past a quota of the caller's workspace (`quota_exceeded`, the limit named; SPEC 6.6); Retry-After for `max_queued`
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: Queue full or shutting down; see Retry-After
          headers:
            Retry-After:
              schema:
                type: integer
                format: int64
                minimum: 0
              description: Seconds to wait before trying again
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/jobs/{id}:
    get:
      tags:
      - jobs
      summary: One job, with its spec.
      operationId: get
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: string
          format: uuid
      responses:
        '200':
          description: The job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '404':
          description: No such job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
    delete:
      tags:
      - jobs
      summary: |-
        Cancel a queued or running job (within 100 ms); what was computed is kept. A job that
        has ended already is answered unchanged. With `?purge=true`, delete the job instead
        (SPEC 6.6): a queued or running one is cancelled first, then the job and its
        trajectory go, and the answer is 204.
      operationId: cancel
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: string
          format: uuid
      - name: purge
        in: query
        description: |-
          `true`: delete the job and its trajectory (after cancelling it if it has not
          ended); default `false`: cancel only.
        required: false
        schema:
          type: boolean
      responses:
        '200':
          description: The job as it ended (status `cancelled` unless it had ended before)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '204':
          description: 'With `purge=true`: the job and its trajectory are deleted'
        '400':
          description: A malformed `purge`
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/jobs/{id}/stream:
    get:
      tags:
      - jobs
      summary: |-
        Stream a job over a websocket: `hello`, then `samples` frames from sample `from`
        (default 0) with no gap or repeat, `ensemble_progress` frames for ensembles, and one
        `final` frame.
      operationId: stream
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: string
          format: uuid
      - name: format
        in: query
        description: '`json` (default) or `binary`: how the samples travel.'
        required: false
        schema:
          $ref: '#/components/schemas/StreamFormat'
      - name: from
        in: query
        description: |-
          The index of the first sample to send (default 0). A client that has samples
          0..from-1 and reconnects resumes here instead of receiving them again.
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '101':
          description: 'Switching to the websocket protocol; text frames (Frame) of type `hello`, `samples`, `ensemble_progress` and `final`; with `format=binary` the samples come as binary frames instead: `BSS1`, then little-endian u32 start, count and columns, then the columns as little-endian f64 (docs/wire.md)'
        '400':
          description: Not a websocket upgrade request
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such job
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/jobs/{id}/trajectory:
    get:
      tags:
      - jobs
      summary: |-
        The trajectory: every sample computed so far, as JSON columns or CSV. For an ensemble
        job, its bands (`statistics.bands`, once it ended) or, with `member`, the trajectory of
        that member of one variant, run again alone on its own seed.
      operationId: trajectory
      parameters:
      - name: id
        in: path
        description: Job id
        required: true
        schema:
          type: string
          format: uuid
      - name: format
        in: query
        description: '`json` (default) or `csv`.'
        required: false
        schema:
          $ref: '#/components/schemas/TrajectoryFormat'
      - name: member
        in: query
        description: |-
          Ensemble jobs: the 0-based member whose trajectory to answer. The member is run
          again alone, on its own seed, so it is the same as inside the ensemble. Without it,
          an ensemble job answers its bands.
        required: false
        schema:
          type: integer
          minimum: 0
      - name: variant
        in: query
        description: 'With `member`: the variant, `base` (default) or a `compare` name.'
        required: false
        schema:
          type: string
      responses:
        '200':
          description: 'The columns of SPEC 5.2 (of one run, or of ensemble member `member`); for an ensemble job without `member`, its bands: JSON `statistics.bands` (an empty object until the job ends) or CSV (variant, t, members, then mean/q05/q50/q95 of e, x1..xn, u)'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Trajectory'
            text/csv:
              schema:
                type: string
        '400':
          description: Unknown format, a malformed `member`, or `variant` without `member`
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such job, or no such member or variant in it
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: The stored spec no longer passes validation (the service limits changed)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/presets:
    get:
      tags:
      - presets
      summary: The presets (SPEC 3), then the lab exercises of `--presets` (SPEC 6.6).
      operationId: presets
      responses:
        '200':
          description: Every preset
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PresetList'
  /api/presets/{name}:
    get:
      tags:
      - presets
      summary: One preset with its full spec.
      operationId: preset
      parameters:
      - name: name
        in: path
        description: Preset name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The preset
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PresetDetail'
        '404':
          description: No such preset
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/validate:
    post:
      tags:
      - jobs
      summary: Check a job body without running it.
      operationId: validate
      requestBody:
        description: The same body as POST /api/jobs
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/JobRequest'
        required: true
      responses:
        '200':
          description: 'Valid: the resolved spec and its warnings'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Validated'
        '400':
          description: Malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: Body over 256 KiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: No JSON content type
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: Invalid spec or over a limit
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/whoami:
    get:
      tags:
      - workspaces
      summary: Who is signed in.
      operationId: whoami
      responses:
        '200':
          description: The caller
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/WhoAmI'
        '401':
          description: 'With --auth: no token, or an unknown or expired one'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/workspaces:
    get:
      tags:
      - workspaces
      summary: Every workspace (admin only).
      operationId: list
      responses:
        '200':
          description: The workspaces, oldest first
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/WorkspaceList'
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: Not the admin token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: The server runs without --auth
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
    post:
      tags:
      - workspaces
      summary: Create a workspace with an instructor token and one token per student (admin only).
      operationId: create
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/WorkspaceRequest'
        required: true
      responses:
        '201':
          description: The workspace and its tokens (shown this once)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/WorkspaceCreated'
        '400':
          description: Malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: Not the admin token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: The server runs without --auth
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: A workspace of that name exists
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: Body over 256 KiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: No JSON content type
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: A field out of range, named
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/workspaces/{id}:
    get:
      tags:
      - workspaces
      summary: One workspace (admin only).
      operationId: get
      parameters:
      - name: id
        in: path
        description: Workspace id
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The workspace
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/WorkspaceView'
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: Not the admin token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such workspace
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
    delete:
      tags:
      - workspaces
      summary: 'Delete a workspace: its tokens stop working at once; its jobs stay, for the admin.'
      operationId: delete
      parameters:
      - name: id
        in: path
        description: Workspace id
        required: true
        schema:
          type: string
      responses:
        '204':
          description: Deleted
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: Not the admin token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such workspace
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/workspaces/{id}/class:
    get:
      tags:
      - workspaces
      summary: |-
        The class of a workspace: every student with its runs, last activity and, for each
        exercise with a goal, its best result. For the admin and that workspace's instructor.
      operationId: class
      parameters:
      - name: id
        in: path
        description: Workspace id
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The class table
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ClassTable'
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such workspace, or not the caller's to see
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /api/workspaces/{id}/members/{member}/token:
    post:
      tags:
      - workspaces
      summary: |-
        Revoke a member's token and give it a new one (a token that leaked, a student who lost
        the sheet): the old token stops at once. For the admin and that workspace's instructor.
      operationId: replace_token
      parameters:
      - name: id
        in: path
        description: Workspace id
        required: true
        schema:
          type: string
      - name: member
        in: path
        description: Member (`student-01`, ...)
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The member's new token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/NewToken'
        '401':
          description: No token, or an unknown or expired one
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: No such workspace or member, or not the caller's
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /metrics:
    get:
      tags:
      - operations
      summary: 'Prometheus metrics: jobs by status, queue depth, run durations, simulated steps.'
      operationId: metrics
      responses:
        '200':
          description: Prometheus text exposition format 0.0.4
          content:
            text/plain; version=0.0.4:
              schema:
                type: string
components:
  schemas:
    ActuatorInput:
      type: object
      description: Hysteresis and fault between v and u.
      properties:
        fault:
          oneOf:
          - $ref: '#/components/schemas/FaultInput'
            description: Actuator fault (5)/(83); null for a healthy actuator.
          - type: 'null'
        hysteresis:
          $ref: '#/components/schemas/HysteresisInput'
          description: Backlash-like hysteresis (6)–(8), or none.
      additionalProperties: false
    AxisInput:
      type: object
      description: 'One axis of a sweep: a field path with listed values, or a range.'
      required:
      - path
      properties:
        hi:
          type:
          - object
          - 'null'
          description: The high end of a range (> lo, element by element).
        lo:
          type:
          - object
          - 'null'
          description: 'The low end of a range: a number, or an array (element by element) for an array field.'
        path:
          type: string
          description: |-
            A numeric field of the spec, dotted with array indexes (`controller.lambda.0`), or a
            whole array of numbers (`controller.lambda`).
        points:
          type:
          - integer
          - 'null'
          description: Values of a grid axis over [lo, hi], both ends included (>= 1; 1 gives lo).
          minimum: 0
        scale:
          $ref: '#/components/schemas/AxisScale'
          description: '`linear` (default) or `log`.'
        values:
          type:
          - array
          - 'null'
          items:
            type: object
          description: 'The values to run, in order: numbers, or arrays of numbers for an array field.'
      additionalProperties: false
    AxisScale:
      type: string
      description: How an axis or a tuned parameter spaces its values between lo and hi.
      enum:
      - linear
      - log
    Band:
      type: object
      description: One quantity's band over the grid; NaN (null in JSON) where no member was running.
      required:
      - mean
      - q05
      - q50
      - q95
      properties:
        mean:
          type: array
          items:
            type:
            - number
            - 'null'
            format: double
          description: The mean over the members running at each grid sample.
        q05:
          type: array
          items:
            type:
            - number
            - 'null'
            format: double
          description: The 5% quantile.
        q50:
          type: array
          items:
            type:
            - number
            - 'null'
            format: double
          description: The median.
        q95:
          type: array
          items:
            type:
            - number
            - 'null'
            format: double
          description: The 95% quantile.
    Bands:
      type: object
      description: The bands of one variant on the band grid; besides the keys listed, one band `x1` .. `xn` per state.
      required:
      - t
      - members
      - e
      - u
      - z1_ms
      properties:
        e:
          $ref: '#/components/schemas/Band'
          description: The tracking error e = y - y_d.
        members:
          type: array
          items:
            type: integer
          description: The members still running at each grid sample.
        t:
          type: array
          items:
            type: number
          description: The time [s] of each grid sample.
        u:
          $ref: '#/components/schemas/Band'
          description: The plant input u.
        z1_ms:
          type: array
          items:
            type: number
          description: The mean of z_1^2 over the members running at each grid sample (SPEC 6.4); null where none runs.
      additionalProperties:
        $ref: '#/components/schemas/Band'
        description: The state x_i, under the key `xi`.
    BarrierInput:
      type: string
      description: The Lyapunov function of the backstepping design.
      enum:
      - blf
      - none
    Best:
      type: object
      description: The best candidate with its statistics.
      required:
      - evaluation
      - values
      - feasible
      - statistics
      properties:
        evaluation:
          type: integer
          description: The evaluation it was (0 is the spec itself).
          minimum: 0
        feasible:
          type: boolean
        objective:
          type:
          - number
          - 'null'
          format: double
        statistics:
          $ref: '#/components/schemas/Statistics'
        values:
          type: object
    Change:
      type: object
      description: One field a job changed against its preset.
      required:
      - path
      properties:
        from:
          type:
          - object
          - 'null'
          description: The preset's value; absent when the preset has no such field.
        path:
          type: string
          description: The field, dotted with array indexes in brackets (`controller.lambda[0]`).
        to:
          type:
          - object
          - 'null'
          description: The job's value; absent when the job leaves out a field the preset has.
    CheckResult:
      type: object
      description: One check of a goal with the job's value.
      required:
      - metric
      - ok
      properties:
        above:
          type:
          - number
          - 'null'
          format: double
        below:
          type:
          - number
          - 'null'
          format: double
        metric:
          type: string
        ok:
          type: boolean
        stat:
          type:
          - string
          - 'null'
          description: The statistic graded; absent for a single run.
        value:
          type:
          - number
          - 'null'
          format: double
          description: The job's value; null when the job has none (a run that never settled).
    ClassMember:
      type: object
      description: One student's line of the class table.
      required:
      - member
      - runs
      - exercises
      properties:
        exercises:
          type: object
          description: 'For each exercise with a goal: whether a job passed it, and the best graded job.'
        last_active:
          type:
          - string
          - 'null'
          description: The latest submission or end of one of its jobs (RFC 3339); null before its first.
        member:
          type: string
        runs:
          type: integer
          format: int64
          description: Jobs submitted.
          minimum: 0
    ClassTable:
      type: object
      description: '`GET /api/workspaces/{id}/class`.'
      required:
      - workspace
      - name
      - exercises
      - students
      properties:
        exercises:
          type: object
          description: The exercises with a goal, by name, with their titles.
        name:
          type: string
        students:
          type: array
          items:
            $ref: '#/components/schemas/ClassMember'
          description: Every student of the workspace, in order, those who have not started too.
        workspace:
          type: string
    Constants:
      type: object
      description: The constants document.
      required:
      - statuses
      - metrics
      - ensemble_metrics
      - presets
      - fields
      - examples
      properties:
        ensemble_metrics:
          type: array
          items:
            $ref: '#/components/schemas/MetricInfo'
          description: What ensemble statistics add to the metrics of a run (SPEC 5.5).
        examples:
          type: object
          description: The paper's values for parts of a spec a client may switch on, by path.
        fields:
          type: object
          description: Spec fields by path without array indexes (`sim.dt`, `controller.networks.width`).
          additionalProperties:
            $ref: '#/components/schemas/FieldInfo'
          propertyNames:
            type: string
        metrics:
          type: array
          items:
            $ref: '#/components/schemas/MetricInfo'
          description: The summary fields of SPEC 2.6 and 5.2, in display order.
        presets:
          type: array
          items:
            $ref: '#/components/schemas/PresetName'
          description: The presets of SPEC 3.
        statuses:
          type: array
          items:
            $ref: '#/components/schemas/StatusInfo'
          description: Every job status of SPEC 5.2, in order.
    ConstraintInput:
      type: object
      description: A bound on one metric of a candidate's ensemble.
      required:
      - metric
      properties:
        max:
          type:
          - number
          - 'null'
          format: double
          description: The largest allowed mean (or probability).
        metric:
          type: string
          description: The metric (as in `minimize`).
        min:
          type:
          - number
          - 'null'
          format: double
          description: The smallest allowed mean (or probability).
      additionalProperties: false
    ConstraintsInput:
      type: object
      description: 'State constraints of the paper: |x_i| < kc_i.'
      required:
      - kc
      properties:
        kc:
          type: array
          items:
            type: number
            format: double
          description: Bounds kc_1..kc_n on |x_i| (units of x_i), each > 0.
      additionalProperties: false
    ControllerInput:
      type: object
      description: Gains of the virtual controls (30)/(45), the real control (65) and the adaptive laws (70).
      required:
      - lambda
      - sigma
      - gamma
      - kb
      - networks
      properties:
        adapt:
          type: boolean
          description: Adapt theta by (70); false freezes theta at theta0 (the networks' ablation).
        barrier:
          $ref: '#/components/schemas/BarrierInput'
          description: |-
            `blf`: the barrier Lyapunov function of the paper; `none`: the same backstepping on the
            quartic function V_i = z_i^4 / 4, with no barrier (SPEC 2.4).
        beta:
          type: number
          format: double
          description: Finite-time exponent beta in (0, 1]; 1 gives the asymptotic baseline law.
        gamma:
          type: array
          items:
            type: number
            format: double
          description: Design constants gamma_i > 0 of the network terms.
        kb:
          type: array
          items:
            type: number
            format: double
          description: 'Barriers kb_i > 0 on the error coordinates: |z_i| < kb_i.'
        lambda:
          type: array
          items:
            type: number
            format: double
          description: Gains lambda_i > 0 of the finite-time terms.
        law:
          $ref: '#/components/schemas/LawInput'
          description: |-
            `backstepping`: the paper's law (30)/(45)/(65); `pid`: the PID baseline of
            `controller.pid` on e = y - y_d (SPEC 2.4).
        networks:
          type: array
          items:
            $ref: '#/components/schemas/NetworkInput'
          description: 'RBF network j = 1..n: its inputs Z_j, width and centres.'
        pid:
          oneOf:
          - $ref: '#/components/schemas/PidInput'
            description: Gains of the PID baseline, required with `law = "pid"` (SPEC 2.4).
          - type: 'null'
        sigma:
          type: array
          items:
            type: number
            format: double
          description: Leakage sigma_i >= 0 of the adaptive laws (70).
        theta0:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: Initial adaptive parameters theta_i(0) (default 0).
      additionalProperties: false
    Convergence:
      type: object
      description: The result of a convergence study (SPEC 6.3).
      required:
      - levels
      - members
      - observed_order
      - extrapolated
      - extrapolation
      - error_estimate
      properties:
        error_estimate:
          type: object
          description: |-
            (|value at the spec's dt - extrapolated| + limit_error) / |extrapolated| for each
            metric: the relative discretisation error of the spec's own dt.
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        extrapolated:
          type: object
          description: The estimated limit of each metric as dt -> 0.
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        extrapolation:
          type: object
          description: 'How each limit was estimated: Richardson only where the two finest orders agree.'
          additionalProperties:
            $ref: '#/components/schemas/Extrapolation'
          propertyNames:
            type: string
        levels:
          type: array
          items:
            $ref: '#/components/schemas/ConvergenceLevel'
          description: The levels from the spec's dt (level 0) to the finest.
        limit_error:
          type: object
          description: |-
            The absolute error of each limit (the module's rule: the Richardson correction plus
            the spread of the orders, or twice the larger of the last two changes).
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        members:
          type: integer
          description: Members run at every level (1 without an ensemble).
          minimum: 0
        observed_order:
          type: object
          description: |-
            Observed order of each metric from the three finest levels (null when it cannot be
            observed).
          additionalProperties:
            type:
            - number
            - 'null'
            format: double
          propertyNames:
            type: string
        observed_orders:
          type: object
          description: |-
            The observed order of every three consecutive levels, coarsest first (null where it
            cannot be observed): how stable the order is.
          additionalProperties:
            type: array
            items:
              type:
              - number
              - 'null'
              format: double
          propertyNames:
            type: string
    ConvergenceInput:
      type: object
      description: A convergence study in the step size (SPEC 6.3).
      required:
      - levels
      properties:
        levels:
          type: integer
          format: int32
          description: |-
            Halvings L of dt, 1..8: the study runs L + 1 step sizes with the same control_dt
            and the same Brownian paths.
          minimum: 0
      additionalProperties: false
    ConvergenceLevel:
      type: object
      description: One step size of a study.
      required:
      - dt
      - steps
      - metrics
      - completed
      properties:
        completed:
          type: integer
          description: Members that ran to t_end at this level.
          minimum: 0
        dt:
          type: number
          format: double
          description: 'Integration step [s] of this level: the spec''s dt / 2^level.'
        metrics:
          type: object
          description: Mean of each metric over the members at this level.
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        steps:
          type: integer
          format: int64
          description: Integration steps of a full run at this level.
          minimum: 0
        strong_error:
          type:
          - number
          - 'null'
          format: double
          description: |-
            RMS over members of |x(t_end) - x_finest(t_end)|; null at the finest level (or when
            no member completed at both levels).
    Difference:
      type: object
      description: 'A paired difference between two variants, a minus b, member by member on common Brownian paths: every metric by its name.'
      required:
      - a
      - b
      - output_index
      - control_effort_index
      - ise
      - iae
      - settling_time
      - state_violation_time
      - state_violation_duration
      - end_time
      - max_abs_z
      - max_abs_x
      - min_barrier_margin
      - max_blf
      - min_control_gain
      properties:
        a:
          type: string
          description: The first variant.
        b:
          type: string
          description: The second variant.
        control_effort_index:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'Control Effort Index, eq. (88): sum over samples of u^2.'
        end_time:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'Time [s] at which the run ended: t_end, or the time it ended early.'
        iae:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'Integral of absolute error: sum over samples of |y - y_d| * sample_dt.'
        ise:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'Integral of squared error: output_index * sample_dt.'
        max_abs_alpha:
          type: array
          items:
            $ref: '#/components/schemas/DifferenceSummary'
          description: Observed max |alpha_i| over every step, i = 1..n-1 (SPEC 2.7). One entry per channel.
        max_abs_x:
          type: array
          items:
            $ref: '#/components/schemas/DifferenceSummary'
          description: max |x_i| over every step, i = 1..n. One entry per channel.
        max_abs_z:
          type: array
          items:
            $ref: '#/components/schemas/DifferenceSummary'
          description: max |z_i| over every step, i = 1..n. One entry per channel.
        max_blf:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'max over control instants of the law''s Lyapunov function V: the barrier V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) with controller.barrier = "blf" (the default), the quartic V = sum_i z_i^4 / 4 with "none", 0 with controller.law = "pid" (SPEC 2.4, 6.4).'
        min_barrier_margin:
          type: array
          items:
            $ref: '#/components/schemas/DifferenceSummary'
          description: min (kb_i - |z_i|) over every step, i = 1..n. One entry per channel.
        min_control_gain:
          $ref: '#/components/schemas/DifferenceSummary'
          description: min over steps of the control gain d f_n / d u, which Assumption 1 needs > 0 (SPEC 6.4).
        output_index:
          $ref: '#/components/schemas/DifferenceSummary'
          description: 'Output Index, eq. (87): sum over samples of (y - y_d)^2.'
        settling_time:
          $ref: '#/components/schemas/DifferenceSummary'
          description: First time [s] after which |z_1| stays below the settling band; over the members that settle.
        state_violation_duration:
          $ref: '#/components/schemas/DifferenceSummary'
          description: Total time [s] during which some |x_i| >= kc_i (0 without a violation).
        state_violation_time:
          $ref: '#/components/schemas/DifferenceSummary'
          description: First time [s] with some |x_i| >= kc_i; over the members that violate a constraint.
    DifferenceSummary:
      type: object
      description: |-
        Mean, standard deviation and Student-t 95% interval of a paired difference a - b over
        the members where both variants have the metric.
      required:
      - n
      properties:
        ci95:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: Student-t 95% interval of the mean difference; null for fewer than two pairs.
        mean:
          type:
          - number
          - 'null'
          format: double
          description: The mean difference; null without pairs.
        n:
          type: integer
          description: Members where both variants have the metric.
          minimum: 0
        sd:
          type:
          - number
          - 'null'
          format: double
          description: Standard deviation of the differences (0 for one pair); null without pairs.
    EndedAt:
      type: object
      description: Where and why a run ended before t_end.
      required:
      - time
      - reason
      properties:
        bound:
          type:
          - number
          - 'null'
          format: double
          description: The bound it reached (kb_i or kc_i).
        channel:
          type:
          - integer
          - 'null'
          description: 1-based channel (z_i, x_i or theta_i), when one is to blame.
          minimum: 0
        reason:
          $ref: '#/components/schemas/Status'
          description: '`barrier_crossed`, `diverged`, `state_violation` or `cancelled`.'
        time:
          type: number
          format: double
          description: Time [s] of the step at which the run ended.
        value:
          type:
          - number
          - 'null'
          format: double
          description: The offending value (null when it was not finite).
    EnsembleInfo:
      type: object
      description: The kind of an ensemble or comparison job, known from its submission on.
      required:
      - runs
      - variants
      properties:
        runs:
          type: integer
          description: Members per variant (1 for a comparison without `ensemble`).
          minimum: 0
        variants:
          type: array
          items:
            type: string
          description: 'Variant names in order: `base`, then the `compare` names.'
    EnsembleInput:
      type: object
      description: A Monte Carlo ensemble.
      required:
      - runs
      properties:
        runs:
          type: integer
          description: Number of members N >= 1.
          minimum: 0
        seed:
          type: integer
          format: int64
          description: Ensemble seed S; member k uses a seed derived from S and k.
          minimum: 0
      additionalProperties: false
    ErrorBody:
      type: object
      description: The body of every error answer.
      required:
      - error
      properties:
        error:
          $ref: '#/components/schemas/ErrorInfo'
    ErrorDetail:
      type: object
      description: One problem, where it is and why.
      required:
      - path
      - reason
      properties:
        expected:
          oneOf:
          - $ref: '#/components/schemas/Expected'
            description: |-
              What the field should hold, where it is known: a JSON kind (`number`, `integer`,
              `unsigned integer`, `boolean`, `string`, `array`, `object`), or the names allowed
              there (an object's fields for an unknown field, an enum's variants, the presets; for
              a missing field, its name).
          - type: 'null'
        path:
          type: string
          description: 'Field path: dotted fields with bracketed 0-based indexes, e.g. `controller.kb[1]`.'
        reason:
          type: string
        received:
          type:
          - string
          - 'null'
          description: |-
            What the field held, where it is known: a JSON kind (`number`, `boolean`, `string`,
            `array`, `object`, `null`), `unknown field`, `unknown variant` or `missing field`.
          example: string
    ErrorInfo:
      type: object
      description: What went wrong.
      required:
      - code
      - message
      - details
      properties:
        code:
          type: string
          description: |-
            `malformed_json`, `invalid_spec`, `limit_exceeded`, `not_found`,
            `payload_too_large`, `unsupported_media_type`, `bad_request`, `method_not_allowed`,
            `queue_full`, `busy`, `insufficient_storage`, `shutting_down` or `internal`.
        details:
          type: array
          items:
            $ref: '#/components/schemas/ErrorDetail'
          description: One entry per problem, with its field path (empty for errors without one).
        message:
          type: string
          description: One sentence for a person.
    Evaluation:
      type: object
      description: One candidate the search ran.
      required:
      - values
      - feasible
      - violation
      properties:
        error:
          type:
          - string
          - 'null'
          description: Why the candidate could not run (its spec is invalid), if so.
        feasible:
          type: boolean
          description: True when every constraint holds for this candidate's ensemble.
        objective:
          type:
          - number
          - 'null'
          format: double
          description: |-
            The mean (or probability) of the minimised metric; null when the candidate is
            invalid or no member has the metric.
        values:
          type: object
          description: The tuned fields' values, by path.
          additionalProperties:
            type: number
            format: double
          propertyNames:
            type: string
        violation:
          type: number
          format: double
          description: How far past their bounds the constraints are (0 when feasible; see the module).
    Exercise:
      type: object
      description: What a lab exercise (`--presets DIR`) asks of a student.
      required:
      - title
      - task
      - locked
      properties:
        goal:
          oneOf:
          - $ref: '#/components/schemas/Goal'
            description: What a job must reach to pass, graded by the server; absent without one.
          - type: 'null'
        locked:
          type: array
          items:
            type: string
          description: |-
            Spec paths (`controller.kb`, `controller.kb[0]`) that a job of this preset must
            leave as they are; a change answers 422 naming the path.
        task:
          type: string
          description: Plain text, shown on the dashboard.
        title:
          type: string
    Expected:
      oneOf:
      - type: string
        description: |-
          A JSON kind: `number`, `integer`, `unsigned integer`, `boolean`, `string`, `array`,
          `object`.
      - type: array
        items:
          type: string
        description: |-
          The names allowed: an object's fields, an enum's variants (for a missing field, the
          one that is missing).
      description: 'What a field should hold: a JSON kind, or the names allowed there.'
    Extrapolation:
      type: string
      description: How a metric's limit as dt -> 0 was estimated.
      enum:
      - richardson
      - finest
    FaultInput:
      type: object
      description: 'Actuator fault: u = effectiveness(t) rho(v) + bias(t, x) from the onset on.'
      required:
      - onset
      - effectiveness
      - bias
      properties:
        bias:
          type: string
          description: Additive fault omega(t, x), an expression in t and x1..xn.
        effectiveness:
          type: string
          description: Effectiveness kappa(t) in (0, 1], an expression in t.
        hysteresis_before_onset:
          type: boolean
          description: Apply the hysteresis before the onset too (u = rho(v) instead of u = v).
        onset:
          type: number
          format: double
          description: Onset time t_f [s]; before it u = v.
      additionalProperties: false
    FieldInfo:
      type: object
      description: One spec field.
      properties:
        default:
          description: |-
            The value used when the field is left out.
            Any JSON value: a number, a string, a boolean, an array or an object.
        description:
          type:
          - string
          - 'null'
          description: The help text (units in brackets).
        value_descriptions:
          type: object
          description: What each allowed value means, where the schema says.
          additionalProperties:
            type: string
          propertyNames:
            type: string
        values:
          type:
          - array
          - 'null'
          items:
            type: string
          description: The allowed values of an enumeration, in order.
    Frame:
      oneOf:
      - type: object
        description: 'Once, first: the job, and the names of the columns of the samples.'
        required:
        - job
        - names
        - type
        properties:
          job:
            $ref: '#/components/schemas/JobView'
          names:
            type: array
            items:
              type: string
          type:
            type: string
            enum:
            - hello
      - type: object
        description: |-
          Samples `start`, `start + 1`, ... in column batches, in order, with no gap and no
          repeat.
        required:
        - start
        - columns
        - type
        properties:
          columns:
            type: object
            description: |-
              One array per column name, in the order of the names, all of the same length;
              non-finite values are null.
          start:
            type: integer
            description: The index of the first sample of the batch.
            minimum: 0
          type:
            type: string
            enum:
            - samples
      - type: object
        description: |-
          Ensemble jobs: how many members are done, and the statistics so far (without bands).
          Convergence studies: how many runs (members times levels) are done, without
          statistics.
        required:
        - done
        - runs
        - type
        properties:
          done:
            type: integer
            description: 'Members (of a convergence study: member runs) done.'
            minimum: 0
          runs:
            type: integer
            description: 'Members (of a convergence study: members times levels) asked for.'
            minimum: 0
          statistics:
            oneOf:
            - $ref: '#/components/schemas/Statistics'
              description: The statistics over the members done.
            - type: 'null'
          type:
            type: string
            enum:
            - ensemble_progress
      - type: object
        description: |-
          Tuning studies, after each evaluation (after its `ensemble_progress`): the
          evaluations numbered `from`, `from + 1`, ... not sent before on this socket (a late
          joiner gets them all, from 0) and the best so far.
        required:
        - from
        - evaluations
        - budget
        - type
        properties:
          best:
            oneOf:
            - $ref: '#/components/schemas/Best'
              description: |-
                The best candidate so far by the rule of the final `tune.best`; null before the
                first that ran.
            - type: 'null'
          budget:
            type: integer
            description: Evaluations allowed.
            minimum: 0
          evaluations:
            type: array
            items:
              $ref: '#/components/schemas/Evaluation'
            description: The evaluations `from`, `from + 1`, ..., as in the final `tune.evaluations`.
          from:
            type: integer
            description: The number of the first evaluation of the frame.
            minimum: 0
          type:
            type: string
            enum:
            - tune_progress
      - type: object
        description: 'Once, last: how the job ended.'
        required:
        - status
        - type
        properties:
          convergence:
            oneOf:
            - $ref: '#/components/schemas/Convergence'
              description: The result of a convergence study; absent for other jobs.
            - type: 'null'
          error:
            type:
            - string
            - 'null'
            description: Why a `failed` job failed.
          goal:
            oneOf:
            - $ref: '#/components/schemas/Grade'
              description: 'For a job of a lab exercise with a goal: how it meets it (as in the job).'
            - type: 'null'
          statistics:
            oneOf:
            - $ref: '#/components/schemas/Statistics'
              description: Ensemble statistics; null for single runs.
            - type: 'null'
          status:
            $ref: '#/components/schemas/JobStatus'
          summary:
            oneOf:
            - $ref: '#/components/schemas/Summary'
              description: The metrics of SPEC 2.6 of a single run; null for ensembles.
            - type: 'null'
          sweep:
            oneOf:
            - $ref: '#/components/schemas/SweepResult'
              description: The result of a sweep; absent for other jobs.
            - type: 'null'
          tune:
            oneOf:
            - $ref: '#/components/schemas/TuneResult'
              description: The result of a tuning run; absent for other jobs.
            - type: 'null'
          type:
            type: string
            enum:
            - final
      description: |-
        A text frame of the websocket of `GET /api/jobs/{id}/stream`, tagged by `type`: one
        `hello` first, then `samples` (and `ensemble_progress` for ensemble jobs) in order, and
        one `final` last, after which the server closes the socket.
    FrontPoint:
      type: object
      description: A point on a variant's front, with both objectives' means and intervals.
      required:
      - index
      - output_index
      - control_effort_index
      properties:
        control_effort_index:
          $ref: '#/components/schemas/MetricSummary'
          description: Mean control effort index, eq. (88), with its Student-t interval.
        index:
          type: integer
          description: The point's index in the sweep.
          minimum: 0
        output_index:
          $ref: '#/components/schemas/MetricSummary'
          description: Mean output index, eq. (87), with its Student-t interval.
    GcReport:
      type: object
      description: What a gc did.
      required:
      - deleted
      - bytes_before
      - bytes_after
      properties:
        bytes_after:
          type: integer
          format: int64
          minimum: 0
        bytes_before:
          type: integer
          format: int64
          description: The database's size on disk before and after (bytes; the file and its WAL).
          minimum: 0
        deleted:
          type: integer
          format: int64
          description: Jobs deleted, each with its trajectory.
          minimum: 0
    GcRequest:
      type: object
      description: What `POST /api/admin/gc` deletes.
      required:
      - older_than
      properties:
        older_than:
          type: string
          description: |-
            Jobs that ended longer ago than this go, each with its trajectory: a whole number
            and a unit, `s`, `m`, `h`, `d` or `w` (`30d`, `12h`, `90m`).
      additionalProperties: false
    Goal:
      type: object
      description: What an exercise asks of a job (the `goal` of an exercise file).
      required:
      - checks
      properties:
        checks:
          type: array
          items:
            $ref: '#/components/schemas/GoalCheck'
          description: Every check must hold for the goal to pass.
        runs:
          type: integer
          description: |-
            The least ensemble size graded: 1 grades single runs, more asks for an ensemble of
            at least that many members (default 1).
          minimum: 0
      additionalProperties: false
    GoalCheck:
      type: object
      description: |-
        One bound on a metric: of the summary (SPEC 2.6) for a single run, of the statistics of
        the base variant (SPEC 5.5) for an ensemble.
      required:
      - metric
      properties:
        above:
          type:
          - number
          - 'null'
          format: double
          description: The value must be above this.
        below:
          type:
          - number
          - 'null'
          format: double
          description: The value must be below this.
        metric:
          type: string
          description: |-
            A metric of the summary (`output_index`, `settling_time`, `max_abs_z[0]`, ...) or an
            outcome of the statistics (`p_barrier_crossed`, `p_settled`, ...).
        stat:
          type:
          - string
          - 'null'
          description: |-
            For an ensemble: `mean` (default), `min`, `max`, `sd`, `ci95_low` or `ci95_high` of
            a metric; `p` (default), `ci95_low` or `ci95_high` of an outcome. Not used for a
            single run.
      additionalProperties: false
    Grade:
      type: object
      description: How a finished job of an exercise meets its goal.
      required:
      - graded
      - checks
      properties:
        checks:
          type: array
          items:
            $ref: '#/components/schemas/CheckResult'
          description: Each check with the job's value; empty when not graded.
        graded:
          type: boolean
          description: False when the job cannot be graded (see `reason`).
        passed:
          type:
          - boolean
          - 'null'
          description: Whether every check holds; absent when not graded.
        reason:
          type:
          - string
          - 'null'
          description: |-
            Why the job is not graded (an ensemble smaller than the goal's `runs`, a job that
            did not finish).
    GridInput:
      type: object
      description: '`per_axis` evenly spaced points from `lo` to `hi` on every input axis.'
      required:
      - lo
      - hi
      - per_axis
      properties:
        hi:
          type: number
          format: double
          description: Highest grid value on every axis.
        lo:
          type: number
          format: double
          description: Lowest grid value on every axis.
        per_axis:
          type: integer
          description: Number of points on every axis (>= 1).
          minimum: 0
      additionalProperties: false
    Health:
      type: object
      description: '`GET /api/health`.'
      required:
      - status
      - version
      - workers
      - running
      - queue_depth
      - queue_capacity
      properties:
        queue_capacity:
          type: integer
          minimum: 0
        queue_depth:
          type: integer
          minimum: 0
        running:
          type: integer
          minimum: 0
        status:
          type: string
          description: '`ok`, or `shutting_down`.'
        version:
          type: string
        workers:
          type: integer
          minimum: 0
    HysteresisInput:
      oneOf:
      - type: object
        description: d rho/dt = alpha |dv/dt| (c v - rho) + b1 dv/dt, with c > b1 > 0.
        required:
        - alpha
        - c
        - b1
        - model
        properties:
          alpha:
            type: number
            format: double
            description: Rate alpha >= 0 at which rho approaches c v.
          b1:
            type: number
            format: double
            description: Slope b1 inside the loop, 0 < b1 < c.
          c:
            type: number
            format: double
            description: Slope c of the branches.
          model:
            type: string
            enum:
            - backlash_like
          rho0:
            type: number
            format: double
            description: rho just before t = 0.
      - type: object
        description: rho = v.
        required:
        - model
        properties:
          model:
            type: string
            enum:
            - none
      description: The hysteresis model.
    JobList:
      type: object
      description: A page of jobs, newest first.
      required:
      - jobs
      - total
      properties:
        jobs:
          type: array
          items:
            $ref: '#/components/schemas/JobView'
          description: The jobs, without their specs.
        total:
          type: integer
          format: int64
          description: Jobs in the database.
          minimum: 0
    JobRequest:
      oneOf:
      - $ref: '#/components/schemas/PresetJob'
      - $ref: '#/components/schemas/SpecInput'
      description: |-
        A job body: a full spec, or a preset with a merge patch (documentation only; the
        handlers read the body as JSON and resolve it with `sim::prepare`).
    JobStatus:
      type: string
      description: How a job stands or ended (SPEC 5.2).
      enum:
      - queued
      - running
      - completed
      - barrier_crossed
      - diverged
      - state_violation
      - cancelled
      - failed
      - interrupted
    JobView:
      type: object
      description: 'A job: its spec, state, progress and, once it ended, its summary.'
      required:
      - id
      - status
      - created_at
      - warnings
      - progress
      - attempts
      properties:
        attempts:
          type: integer
          format: int32
          description: |-
            Runs started: a run cut short by a crash (of the server, or of the replica that ran
            it) counts; a job found running after two is `failed` (SPEC 5.4, 6.7).
          minimum: 0
        changes:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/Change'
          description: |-
            What the job changed against `changes_against` (its preset, or for a full spec the
            built-in preset it is closest to): `[{"path", "from", "to"}]`; absent when it is
            close to none.
        changes_against:
          type:
          - string
          - 'null'
          description: The preset `changes` are counted against.
        convergence:
          oneOf:
          - $ref: '#/components/schemas/Convergence'
            description: The result of a convergence study (SPEC 6.3), once it ended; absent for other jobs.
          - type: 'null'
        created_at:
          type: string
          description: RFC 3339, UTC, milliseconds.
        ensemble:
          oneOf:
          - $ref: '#/components/schemas/EnsembleInfo'
            description: |-
              For an ensemble or comparison (SPEC 5.5), its members per variant and its variant
              names, from submission on; null for a single run.
          - type: 'null'
        error:
          type:
          - string
          - 'null'
          description: Why a `failed` job failed.
        finished_at:
          type:
          - string
          - 'null'
        goal:
          oneOf:
          - $ref: '#/components/schemas/Grade'
            description: |-
              For a job of a lab exercise with a goal (SPEC 6.6), once it ended: whether it
              passed, each check with the job's value, or `graded: false` and the reason.
          - type: 'null'
        id:
          type: string
          format: uuid
        owner:
          oneOf:
          - $ref: '#/components/schemas/Owner'
            description: Who submitted it, with `--auth` (SPEC 6.6); absent otherwise.
          - type: 'null'
        preset:
          type:
          - string
          - 'null'
          description: The preset the job started from, if any.
        progress:
          $ref: '#/components/schemas/Progress'
        runner:
          type:
          - string
          - 'null'
          description: |-
            The replica that ran the job, or runs it: `host:pid` (SPEC 6.7); absent until a
            run started.
        runners:
          type:
          - object
          - 'null'
          description: |-
            For a finished ensemble, comparison, sweep or convergence study: how many of its
            items (members of every variant, (point, member) pairs, (member, level) runs) each
            replica ran, by `host:pid` (SPEC 6.7); absent for other jobs.
        spec:
          oneOf:
          - $ref: '#/components/schemas/SpecInput'
            description: The full resolved spec (presets and overrides applied); absent in listings.
          - type: 'null'
        started_at:
          type:
          - string
          - 'null'
        statistics:
          oneOf:
          - $ref: '#/components/schemas/Statistics'
            description: Ensemble statistics (SPEC 5.5); null for single runs. Listings leave out `bands`.
          - type: 'null'
        status:
          $ref: '#/components/schemas/JobStatus'
        summary:
          oneOf:
          - $ref: '#/components/schemas/Summary'
            description: The metrics of SPEC 2.6 once the run ended.
          - type: 'null'
        sweep:
          oneOf:
          - $ref: '#/components/schemas/SweepResult'
            description: |-
              The points of a sweep (SPEC 6.5), those finished so far while it runs; absent for
              other jobs and in listings.
          - type: 'null'
        tune:
          oneOf:
          - $ref: '#/components/schemas/TuneResult'
            description: |-
              The evaluations of a tuning run (SPEC 6.5), so far while it runs, with the best and
              its validation once it ended; absent for other jobs and in listings.
          - type: 'null'
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Warning'
          description: Warnings of the feasibility checks (SPEC 2.7).
    LawInput:
      type: string
      description: The control law.
      enum:
      - backstepping
      - pid
    MetricInfo:
      type: object
      description: One metric of a summary or of ensemble statistics.
      required:
      - name
      - description
      properties:
        better:
          type:
          - string
          - 'null'
          description: 'Which way is better, where one is: `lower` or `higher`.'
        description:
          type: string
          description: 'What it measures: the doc comment of the summary field.'
        name:
          type: string
          description: The field name in the summary (or in a variant's statistics).
        per_channel:
          type:
          - string
          - 'null'
          description: |-
            For a metric with one entry per channel, the symbol of the channel: entry i is
            channel i + 1 (`z`, `x`), or i + 2 for `alpha`.
        unit:
          type:
          - string
          - 'null'
          description: Unit of the value when it is a time (`s`, `ms`); null otherwise.
    MetricSummary:
      type: object
      description: |-
        Mean, standard deviation, Student-t 95% interval, min and max of a metric over the
        members that have it.
      required:
      - n
      properties:
        ci95:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: Student-t 95% interval of the mean; null for fewer than two members.
        max:
          type:
          - number
          - 'null'
          format: double
          description: The largest value; null without members.
        mean:
          type:
          - number
          - 'null'
          format: double
          description: The mean; null without members.
        min:
          type:
          - number
          - 'null'
          format: double
          description: The smallest value; null without members.
        n:
          type: integer
          description: Members that have the metric.
          minimum: 0
        sd:
          type:
          - number
          - 'null'
          format: double
          description: Sample standard deviation (0 for one member); null without members.
    NetworkInput:
      type: object
      description: One Gaussian RBF network P_j(Z_j) with nodes exp(-||Z - c_k||^2 / width^2).
      required:
      - inputs
      - width
      properties:
        centres:
          type:
          - array
          - 'null'
          items:
            type: array
            items:
              type: number
              format: double
          description: Explicit centres, one list of input values a node (give this or `grid`).
        grid:
          oneOf:
          - $ref: '#/components/schemas/GridInput'
            description: Centres on a uniform tensor grid (give this or `centres`).
          - type: 'null'
        inputs:
          type: array
          items:
            type: string
          description: 'Input signals: x1..xn, yd, yd_dot, yd_ddot, theta1..thetan, z1..zj.'
        width:
          type: number
          format: double
          description: Node width eta > 0.
      additionalProperties: false
    NewToken:
      type: object
      description: A member's new token.
      required:
      - member
      - token
      properties:
        member:
          type: string
        token:
          type: string
          description: Shown this once; the member's old token stopped working.
    NoiseChannels:
      type: string
      description: How the Brownian motion enters the channels.
      enum:
      - shared
      - independent
    NoiseInput:
      type: object
      description: The Brownian motion w of eq. (1).
      properties:
        channels:
          $ref: '#/components/schemas/NoiseChannels'
          description: '`shared`: one scalar w for every channel (as printed); `independent`: one per channel.'
        intensity:
          type: number
          format: double
          description: 'Scale of the Brownian increments: 1 is the model as written, 0 is deterministic.'
        seed:
          type: integer
          format: int64
          description: Seed of the random number generator; the same seed gives the same path.
          minimum: 0
      additionalProperties: false
    OnStateViolation:
      type: string
      description: What a state-constraint violation does.
      enum:
      - record
      - stop
    Owner:
      type: object
      description: 'Who owns a job: a member of a workspace.'
      required:
      - workspace
      - member
      properties:
        member:
          type: string
          description: 'The member''s name in it: `instructor`, `student-01`, ...'
        workspace:
          type: string
          description: The workspace's id.
    ParameterInput:
      type: object
      description: One tuned field.
      required:
      - path
      - lo
      - hi
      properties:
        hi:
          type: number
          format: double
          description: The largest value tried (> lo).
        lo:
          type: number
          format: double
          description: The smallest value tried.
        path:
          type: string
          description: A numeric field of the spec, dotted with array indexes (`controller.lambda.0`).
        scale:
          $ref: '#/components/schemas/AxisScale'
          description: '`linear` (default) or `log`: the search moves in log space (lo > 0).'
      additionalProperties: false
    PidInput:
      type: object
      description: The PID baseline on e = y - y_d with the derivative on the measurement (SPEC 2.4).
      required:
      - kp
      - ki
      - kd
      properties:
        kd:
          type: number
          format: double
          description: |-
            Derivative gain kd >= 0 [s], on the filtered dy/dt (needs order >= 2: theta2 holds
            the filter).
        ki:
          type: number
          format: double
          description: Integral gain ki >= 0 [1/s].
        kp:
          type: number
          format: double
          description: Proportional gain kp >= 0.
        tf:
          type: number
          format: double
          description: Time constant tf > 0 [s] of the first-order filter of y for the derivative.
        v_max:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Bound v_max > 0 on |v| (units of v); the integrator holds while v is at the bound
            and e would drive it further (anti-windup). Omit for no bound.
      additionalProperties: false
    PlantInput:
      oneOf:
      - type: object
        description: |-
          Example 1, eq. (82): second order, f1 = x1^2 + 5 x2 + 0.5 sin(x1^2),
          f2 = x2^2 sin(x2^2) + 3u + sin(u^2), psi = (sin x1, cos(x1 x2)).
        required:
        - model
        properties:
          model:
            type: string
            enum:
            - example1
      - type: object
        description: 'Example 2, eqs. (89)/(90): single-link arm, x1 angle [rad], x2 angular velocity [rad/s].'
        required:
        - model
        properties:
          damping:
            type: number
            format: double
            description: Viscous damping d [N m s/rad].
          gravity:
            type: number
            format: double
            description: Gravitational acceleration g [m/s^2].
          length:
            type: number
            format: double
            description: Link length l [m].
          mass:
            type: number
            format: double
            description: Link mass m [kg].
          model:
            type: string
            enum:
            - manipulator
      - type: object
        description: |-
          Any order 1..8: drift f_i and diffusion psi_i as expressions in t, x1..xn and u
          (u in the last drift only). Drift i may use x1..x_{i+1}, diffusion i x1..x_i.
        required:
        - drift
        - diffusion
        - model
        properties:
          diffusion:
            type: array
            items:
              type: string
            description: Diffusion expressions psi_1..psi_n.
          drift:
            type: array
            items:
              type: string
            description: Drift expressions f_1..f_n.
          model:
            type: string
            enum:
            - custom
      description: The plant model.
    PointResult:
      type: object
      description: One finished point of a sweep.
      required:
      - index
      - values
      - statistics
      properties:
        index:
          type: integer
          description: The point's place in the sweep (row-major over the grid, or the hypercube's order).
          minimum: 0
        statistics:
          $ref: '#/components/schemas/Statistics'
          description: The statistics of every variant at this point (SPEC 5.5, without bands).
        values:
          type: object
          description: The value of each axis at this point, by path.
    PresetDetail:
      type: object
      description: '`GET /api/presets/{name}`.'
      required:
      - name
      - description
      - spec
      properties:
        description:
          type: string
        exercise:
          oneOf:
          - $ref: '#/components/schemas/Exercise'
            description: A lab exercise's title, task and locked paths; absent for the built-in presets.
          - type: 'null'
        name:
          type: string
        spec:
          $ref: '#/components/schemas/SpecInput'
    PresetInfo:
      type: object
      description: A preset in the list.
      required:
      - name
      - description
      properties:
        description:
          type: string
        exercise:
          oneOf:
          - $ref: '#/components/schemas/Exercise'
            description: |-
              A lab exercise's (`--presets`, SPEC 6.6): its title, its task text and the spec
              paths a job of it may not change; absent for the built-in presets.
          - type: 'null'
        name:
          type: string
    PresetJob:
      type: object
      description: A preset with overrides.
      required:
      - preset
      properties:
        overrides:
          type:
          - object
          - 'null'
          description: A JSON merge patch (RFC 7386) applied to the preset's spec.
        preset:
          type: string
          description: A preset name (see `GET /api/presets`).
      additionalProperties: false
    PresetList:
      type: object
      description: '`GET /api/presets`.'
      required:
      - presets
      properties:
        presets:
          type: array
          items:
            $ref: '#/components/schemas/PresetInfo'
    PresetName:
      type: object
      description: A preset's name and description.
      required:
      - name
      - description
      properties:
        description:
          type: string
        name:
          type: string
    Progress:
      type: object
      description: How far a job got.
      required:
      - t
      - t_end
      - samples
      properties:
        runs:
          type:
          - integer
          - 'null'
          description: Ensemble members asked for (ensemble jobs only).
          minimum: 0
        runs_done:
          type:
          - integer
          - 'null'
          description: |-
            Ensemble members done (ensemble jobs only; a member is done once every variant ran
            it): updated while the job runs; at the end, the members the statistics cover.
          minimum: 0
        samples:
          type: integer
          format: int64
          description: Samples computed so far.
          minimum: 0
        t:
          type: number
          format: double
          description: Time [s] of the last computed sample.
        t_end:
          type: number
          format: double
    Proportion:
      type: object
      description: A proportion k/n with its 95% Wilson score interval.
      required:
      - k
      - n
      properties:
        ci95:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: Wilson score 95% interval; null without members.
        k:
          type: integer
          description: Members with the event.
          minimum: 0
        n:
          type: integer
          description: Members.
          minimum: 0
        p:
          type:
          - number
          - 'null'
          format: double
          description: k / n; null without members.
    Quota:
      type: object
      description: Limits on each member of a workspace (SPEC 6.6); `null` for no limit.
      properties:
        max_queued:
          type:
          - integer
          - 'null'
          format: int32
          description: Jobs of one member waiting to run; a submission beyond answers 429.
          default: 4
          minimum: 0
        max_running:
          type:
          - integer
          - 'null'
          format: int32
          description: Jobs of one member running at once; more wait their turn in the queue.
          default: 1
          minimum: 0
        max_samples_per_job:
          type:
          - integer
          - 'null'
          format: int64
          description: Samples one run records; beyond answers 429.
          default: 200001
          minimum: 0
        max_steps_per_job:
          type:
          - integer
          - 'null'
          format: int64
          description: |-
            The cost of one job in member-steps, the same count as the service's job cost
            limit (SPEC 2.7): points (a sweep's, a tune's evaluations) x variants x levels'
            step factor x (members + fault tables) x time points; beyond answers 429.
          default: 100000000
          minimum: 0
      additionalProperties: false
    ReferenceInput:
      type: object
      description: y_d(t) = offset + sum_k amplitude_k sin(frequency_k t + phase_k).
      properties:
        offset:
          type: number
          format: double
          description: Constant offset of y_d.
        sines:
          type: array
          items:
            $ref: '#/components/schemas/SineInput'
          description: The sine terms.
      additionalProperties: false
    Role:
      type: string
      description: Who a member is, as a token says.
      enum:
      - admin
      - instructor
      - student
    Scheme:
      type: string
      description: The stepping scheme.
      enum:
      - euler_maruyama
      - milstein
      - rk4
      - dopri5
    SimInput:
      type: object
      description: Time stepping (SPEC 2.5).
      required:
      - x0
      properties:
        atol:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Absolute tolerance of the step-size control of `dopri5` (SPEC 6.2); only with it.
            Default 1e-5.
        control_dt:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Control period [s] of the sampled-data controller (SPEC 6.1): v, rho and the
            adaptive rates are computed at multiples of it and held in between. It must be dt
            times a power of two (1, 2, 4, ...); 0 makes the controller continuous-time (part of
            the right-hand side at every step and stage). Default: dt.
        dt:
          type: number
          format: double
          description: Integration step dt [s].
        on_state_violation:
          $ref: '#/components/schemas/OnStateViolation'
          description: 'What a state-constraint violation |x_i| >= kc_i does: `record` it or `stop` the run.'
        path_dt:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Interval H [s] of the Brownian path (SPEC 6.1): the path is drawn interval by
            interval and bisected down to dt, so runs with the same H and seed share one path
            whatever their dt and control period. dt times a power of two. Default: the control
            period (dt for a continuous-time controller). Set it to compare control periods on
            one path.
        rtol:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Relative tolerance of the step-size control of `dopri5` (SPEC 6.2); only with it.
            Default 1e-5.
        sample_dt:
          type: number
          format: double
          description: Interval between recorded samples [s], a multiple of dt.
        scheme:
          $ref: '#/components/schemas/Scheme'
          description: Integration scheme.
        settling_band:
          type: number
          format: double
          description: Band on |z1| for the settling time (default 0.05).
        settling_dwell:
          type:
          - number
          - 'null'
          format: double
          description: |-
            How long [s] |z1| must stay inside the band at the end of a run for it to count as
            settled (SPEC 6.4). Default: 10 % of t_end.
        t_end:
          type: number
          format: double
          description: End time [s].
        x0:
          type: array
          items:
            type: number
            format: double
          description: Initial state x(0), one value per state.
      additionalProperties: false
    SineInput:
      type: object
      description: One sine term of the reference.
      required:
      - amplitude
      - frequency
      properties:
        amplitude:
          type: number
          format: double
          description: Amplitude a_k (units of x1).
        frequency:
          type: number
          format: double
          description: Angular frequency w_k [rad/s].
        phase:
          type: number
          format: double
          description: Phase phi_k [rad].
      additionalProperties: false
    SpecInput:
      type: object
      description: 'A full simulation spec: plant, reference, constraints, controller, actuator, noise, sim.'
      required:
      - plant
      - reference
      - controller
      - sim
      properties:
        actuator:
          $ref: '#/components/schemas/ActuatorInput'
          description: Hysteresis and actuator fault between the controller output v and the plant input u.
        compare:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/VariantInput'
          description: Variants run on the same noise paths as the base spec (SPEC 5.5).
        constraints:
          oneOf:
          - $ref: '#/components/schemas/ConstraintsInput'
            description: State constraints |x_i| < kc_i. Omit for no constraint check.
          - type: 'null'
        controller:
          $ref: '#/components/schemas/ControllerInput'
          description: Controller gains and networks, eqs. (30), (45), (65), (70).
        convergence:
          oneOf:
          - $ref: '#/components/schemas/ConvergenceInput'
            description: |-
              A convergence study: the spec at dt, dt/2, ..., dt/2^levels on one Brownian path
              (SPEC 6.3).
          - type: 'null'
        ensemble:
          oneOf:
          - $ref: '#/components/schemas/EnsembleInput'
            description: 'Monte Carlo: run the spec on N noise paths (SPEC 5.5).'
          - type: 'null'
        noise:
          $ref: '#/components/schemas/NoiseInput'
          description: The Brownian noise driving the diffusion terms.
        plant:
          $ref: '#/components/schemas/PlantInput'
          description: 'The plant, eq. (1): a built-in model or drift and diffusion expressions.'
        reference:
          $ref: '#/components/schemas/ReferenceInput'
          description: The reference y_d(t) to track, a sum of sines.
        sim:
          $ref: '#/components/schemas/SimInput'
          description: Time stepping and initial state.
        sweep:
          oneOf:
          - $ref: '#/components/schemas/SweepInput'
            description: |-
              A sweep over numeric fields: the spec at every point of a grid or Latin hypercube
              (SPEC 6.5).
          - type: 'null'
        tune:
          oneOf:
          - $ref: '#/components/schemas/TuneInput'
            description: Gain tuning under chance constraints (SPEC 6.5).
          - type: 'null'
      additionalProperties: false
    StateViolation:
      type: object
      description: The first state-constraint violation and the time spent outside the constraints.
      required:
      - time
      - channel
      - value
      - bound
      - duration
      properties:
        bound:
          type: number
          format: double
          description: kc_i.
        channel:
          type: integer
          description: 1-based channel i of that first violation.
          minimum: 0
        duration:
          type: number
          format: double
          description: Total time [s] during which some |x_i| >= kc_i.
        time:
          type: number
          format: double
          description: First time [s] with |x_i| >= kc_i.
        value:
          type: number
          format: double
          description: x_i then.
    Statistics:
      type: object
      description: The statistics of a study over the members that finished.
      required:
      - differences
      - requested_runs
      - runs
      - variants
      properties:
        bands:
          type:
          - object
          - 'null'
          description: |-
            Per variant, the mean and 5/50/95% quantiles of e = y - y_d, each x_i and u at each
            sample of the band grid. Only in the final statistics, and left out of listings.
          additionalProperties:
            $ref: '#/components/schemas/Bands'
          propertyNames:
            type: string
        differences:
          type: array
          items:
            $ref: '#/components/schemas/Difference'
          description: |-
            Every pair of variants (a before b in the order `base`, then the `compare` names),
            a minus b, paired member by member.
        requested_runs:
          type: integer
          description: Members asked for (per variant).
          minimum: 0
        runs:
          type: integer
          description: Members whose every variant finished, over which the statistics are taken.
          minimum: 0
        variants:
          type: object
          description: 'The statistics of each variant by name: `base` and the `compare` names.'
          additionalProperties:
            $ref: '#/components/schemas/VariantStatistics'
          propertyNames:
            type: string
    Status:
      type: string
      description: |-
        How a run ended (SPEC 5.2). A job's lifecycle around its run (queued, running, failed,
        interrupted) is the job service's.
      enum:
      - completed
      - barrier_crossed
      - diverged
      - state_violation
      - cancelled
    StatusInfo:
      type: object
      description: One job status.
      required:
      - name
      - final
      - ends_early
      - description
      properties:
        description:
          type: string
          description: What the status means.
        ends_early:
          type: boolean
          description: A final status of a run that stopped before t_end.
        final:
          type: boolean
          description: True once a job with this status will not change any more.
        name:
          $ref: '#/components/schemas/JobStatus'
          description: The status as the API writes it.
    StreamFormat:
      type: string
      description: How a stream sends its samples.
      enum:
      - json
      - binary
    Summary:
      type: object
      description: The metrics of SPEC 2.6 and the run's bookkeeping (SPEC 5.2).
      required:
      - output_index
      - control_effort_index
      - ise
      - iae
      - max_abs_z
      - max_abs_x
      - min_barrier_margin
      - max_abs_alpha
      - alpha_bound
      - settled
      - max_blf
      - steps
      - samples
      - wall_ms
      - warnings
      properties:
        alpha_bound:
          type: array
          items:
            type:
            - number
            - 'null'
            format: double
          description: The bound A_i = kc_i - kb_i that the theory asks |alpha_{i-1}| to stay below.
        control_effort_index:
          type: number
          format: double
          description: 'Eq. (88): sum over samples of u^2.'
        ended_at:
          oneOf:
          - $ref: '#/components/schemas/EndedAt'
            description: Set when the run ended before t_end.
          - type: 'null'
        iae:
          type: number
          format: double
          description: sum over samples of |y - y_d| * sample_dt.
        ise:
          type: number
          format: double
          description: output_index * sample_dt.
        max_abs_alpha:
          type: array
          items:
            type: number
            format: double
          description: Observed max |alpha_{i-1}|, i = 2..n (SPEC 2.7).
        max_abs_x:
          type: array
          items:
            type: number
            format: double
          description: max |x_i| over every step.
        max_abs_z:
          type: array
          items:
            type: number
            format: double
          description: max |z_i| over every step, i = 1..n.
        max_blf:
          type: number
          format: double
          description: |-
            max over control instants of the law's Lyapunov function V: the barrier
            V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) with `controller.barrier = "blf"` (the
            default), the quartic V = sum_i z_i^4 / 4 with `"none"`, 0 with `controller.law =
            "pid"` (SPEC 2.4, 6.4).
        min_barrier_margin:
          type: array
          items:
            type: number
            format: double
          description: min (kb_i - |z_i|) over every step.
        min_control_gain:
          type:
          - number
          - 'null'
          format: double
          description: |-
            min over steps of the control gain d f_n / d u, which Assumption 1 needs > 0
            (SPEC 6.4); null when it cannot be derived (a custom drift with abs, sign, min, max).
        min_control_gain_time:
          type:
          - number
          - 'null'
          format: double
          description: Time [s] of that minimum.
        output_index:
          type: number
          format: double
          description: 'Eq. (87): sum over samples of (y - y_d)^2.'
        samples:
          type: integer
          format: int64
          description: Samples recorded.
          minimum: 0
        settled:
          type: boolean
          description: 'Whether the run settled: completed with |z_1| inside the band for the dwell at the end.'
        settling_time:
          type:
          - number
          - 'null'
          format: double
          description: |-
            First time [s] after which |z_1| stays below the settling band, when it stays there
            for at least `sim.settling_dwell` before t_end (SPEC 6.4); null otherwise.
        state_violation:
          oneOf:
          - $ref: '#/components/schemas/StateViolation'
            description: The first state-constraint violation, or null.
          - type: 'null'
        steps:
          type: integer
          format: int64
          description: Steps taken.
          minimum: 0
        wall_ms:
          type: number
          format: double
          description: Wall-clock time of the run [ms].
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Warning'
          description: Warnings of the feasibility checks.
    SweepInput:
      type: object
      description: A sweep over numeric fields of the spec (SPEC 6.5).
      required:
      - axes
      properties:
        axes:
          type: array
          items:
            $ref: '#/components/schemas/AxisInput'
          description: The swept fields, one axis each.
        mode:
          $ref: '#/components/schemas/SweepMode'
          description: '`grid` (default) or `latin`.'
        samples:
          type:
          - integer
          - 'null'
          description: Points of a `latin` sweep (required there; not used by a grid).
          minimum: 0
        seed:
          type:
          - integer
          - 'null'
          format: int64
          description: Seed of a `latin` sweep's placement (default 1).
          minimum: 0
      additionalProperties: false
    SweepMode:
      type: string
      description: How a sweep places its points.
      enum:
      - grid
      - latin
    SweepResult:
      type: object
      description: The result of a sweep (SPEC 6.5).
      required:
      - axes
      - requested_points
      - points
      - pareto
      - fronts
      properties:
        axes:
          type: array
          items:
            type: string
          description: The swept paths, in the order of the axes.
        fronts:
          type: object
          description: The same fronts with the means and intervals of both objectives.
          additionalProperties:
            type: array
            items:
              $ref: '#/components/schemas/FrontPoint'
          propertyNames:
            type: string
        pareto:
          type: object
          description: |-
            For each variant, the indices of the points on the front of mean output index
            against mean control effort index, in increasing effort.
          additionalProperties:
            type: array
            items:
              type: integer
              minimum: 0
          propertyNames:
            type: string
        points:
          type: array
          items:
            $ref: '#/components/schemas/PointResult'
          description: The finished points, in index order.
        requested_points:
          type: integer
          description: Points the sweep has.
          minimum: 0
    Trajectory:
      type: object
      description: A trajectory as named columns, one value per recorded sample.
      required:
      - names
      - columns
      properties:
        columns:
          type: object
          description: One array per name.
        names:
          type: array
          items:
            type: string
          description: 'Column names in order: t, yd, x1..xn, z1..zn, alpha1..alpha{n-1}, theta1..thetan, v, rho, u.'
    TrajectoryFormat:
      type: string
      description: The format of a trajectory.
      enum:
      - json
      - csv
    TuneInput:
      type: object
      description: Gain tuning under chance constraints (SPEC 6.5).
      required:
      - parameters
      - minimize
      - budget
      properties:
        budget:
          type: integer
          description: Evaluations (ensembles) the search may spend, the first candidate included (>= 1).
          minimum: 0
        minimize:
          type: string
          description: |-
            The metric whose ensemble mean is minimised (`output_index`, ...,
            `p_barrier_crossed`, `p_state_violation`).
        parameters:
          type: array
          items:
            $ref: '#/components/schemas/ParameterInput'
          description: The tuned fields with their bounds; the spec's own values are the first candidate.
        seed:
          type:
          - integer
          - 'null'
          format: int64
          description: 'Seed of the validation ensemble, run on fresh paths (default: the ensemble seed + 1).'
          minimum: 0
        subject_to:
          type: array
          items:
            $ref: '#/components/schemas/ConstraintInput'
          description: Bounds on the ensemble means (or probabilities) of other metrics.
      additionalProperties: false
    TuneResult:
      type: object
      description: The result of a tuning run (SPEC 6.5).
      required:
      - method
      - minimize
      - subject_to
      - budget
      - seed
      - evaluations
      properties:
        best:
          oneOf:
          - $ref: '#/components/schemas/Best'
            description: The best candidate (none only when cancelled before the first finished).
          - type: 'null'
        budget:
          type: integer
          description: Evaluations allowed.
          minimum: 0
        evaluations:
          type: array
          items:
            $ref: '#/components/schemas/Evaluation'
          description: Every candidate, in the order it ran.
        method:
          type: string
          description: 'The search method: `nelder_mead`.'
        minimize:
          type: string
          description: The minimised metric.
        seed:
          type: integer
          format: int64
          description: The ensemble seed of every evaluation (the common paths).
          minimum: 0
        subject_to:
          type: array
          items:
            $ref: '#/components/schemas/ConstraintInput'
          description: The constraints, as given.
        validation:
          oneOf:
          - $ref: '#/components/schemas/Validation'
            description: The best re-run on fresh paths; none when cancelled.
          - type: 'null'
    Validated:
      type: object
      description: The answer of `POST /api/validate`.
      required:
      - spec
      - warnings
      properties:
        spec:
          $ref: '#/components/schemas/SpecInput'
          description: The full resolved spec.
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Warning'
    Validation:
      type: object
      description: The best candidate re-run on fresh paths.
      required:
      - seed
      - constraints_hold
      - statistics
      properties:
        constraints_hold:
          type: boolean
          description: True when every constraint holds on the fresh paths.
        objective:
          type:
          - number
          - 'null'
          format: double
        seed:
          type: integer
          format: int64
          description: The ensemble seed of the fresh paths.
          minimum: 0
        statistics:
          $ref: '#/components/schemas/Statistics'
    VariantInput:
      type: object
      description: A variant of the base spec, compared on the same noise paths.
      required:
      - name
      properties:
        name:
          type: string
          description: Variant name (not `base`).
        overrides:
          type: object
          description: JSON merge patch applied to the base spec.
      additionalProperties: false
    VariantStatistics:
      type: object
      description: 'The statistics of one variant: every metric by its name (an object, or an array over the channels), and how the members ended.'
      required:
      - p_barrier_crossed
      - p_completed
      - p_diverged
      - p_state_violation
      - p_settled
      - ms_settling_time
      - status_counts
      - output_index
      - control_effort_index
      - ise
      - iae
      - settling_time
      - state_violation_time
      - state_violation_duration
      - end_time
      - max_abs_z
      - max_abs_x
      - min_barrier_margin
      - max_blf
      - min_control_gain
      properties:
        control_effort_index:
          $ref: '#/components/schemas/MetricSummary'
          description: 'Control Effort Index, eq. (88): sum over samples of u^2.'
        end_time:
          $ref: '#/components/schemas/MetricSummary'
          description: 'Time [s] at which the run ended: t_end, or the time it ended early.'
        iae:
          $ref: '#/components/schemas/MetricSummary'
          description: 'Integral of absolute error: sum over samples of |y - y_d| * sample_dt.'
        ise:
          $ref: '#/components/schemas/MetricSummary'
          description: 'Integral of squared error: output_index * sample_dt.'
        max_abs_alpha:
          type: array
          items:
            $ref: '#/components/schemas/MetricSummary'
          description: Observed max |alpha_i| over every step, i = 1..n-1 (SPEC 2.7). One entry per channel.
        max_abs_x:
          type: array
          items:
            $ref: '#/components/schemas/MetricSummary'
          description: max |x_i| over every step, i = 1..n. One entry per channel.
        max_abs_z:
          type: array
          items:
            $ref: '#/components/schemas/MetricSummary'
          description: max |z_i| over every step, i = 1..n. One entry per channel.
        max_blf:
          $ref: '#/components/schemas/MetricSummary'
          description: 'max over control instants of the law''s Lyapunov function V: the barrier V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) with controller.barrier = "blf" (the default), the quartic V = sum_i z_i^4 / 4 with "none", 0 with controller.law = "pid" (SPEC 2.4, 6.4).'
        min_barrier_margin:
          type: array
          items:
            $ref: '#/components/schemas/MetricSummary'
          description: min (kb_i - |z_i|) over every step, i = 1..n. One entry per channel.
        min_control_gain:
          $ref: '#/components/schemas/MetricSummary'
          description: min over steps of the control gain d f_n / d u, which Assumption 1 needs > 0 (SPEC 6.4).
        ms_settling_time:
          type:
          - number
          - 'null'
          description: 'Settling in mean square (SPEC 6.4): the first band-grid time [s] after which the mean of z_1^2 over the members stays below band^2; null when it does not by t_end or members ended early.'
        output_index:
          $ref: '#/components/schemas/MetricSummary'
          description: 'Output Index, eq. (87): sum over samples of (y - y_d)^2.'
        p_barrier_crossed:
          $ref: '#/components/schemas/Proportion'
          description: Members that ended because some |z_i| reached kb_i.
        p_completed:
          $ref: '#/components/schemas/Proportion'
          description: Members that ran to t_end.
        p_diverged:
          $ref: '#/components/schemas/Proportion'
          description: Members in which a value became non-finite.
        p_settled:
          $ref: '#/components/schemas/Proportion'
          description: 'Members that settled: |z_1| inside the band for the dwell at the end (SPEC 6.4).'
        p_state_violation:
          $ref: '#/components/schemas/Proportion'
          description: Members with some |x_i| >= kc_i at some step, whether they stopped there or not.
        settling_time:
          $ref: '#/components/schemas/MetricSummary'
          description: First time [s] after which |z_1| stays below the settling band; over the members that settle.
        state_violation_duration:
          $ref: '#/components/schemas/MetricSummary'
          description: Total time [s] during which some |x_i| >= kc_i (0 without a violation).
        state_violation_time:
          $ref: '#/components/schemas/MetricSummary'
          description: First time [s] with some |x_i| >= kc_i; over the members that violate a constraint.
        status_counts:
          type: object
          description: Members by how they ended (`completed`, `barrier_crossed`, ...); endings that no member had are left out.
          additionalProperties:
            type: integer
            minimum: 0
    Warning:
      type: object
      description: A warning from the feasibility checks of SPEC 2.7 (the run goes ahead).
      required:
      - path
      - message
      properties:
        message:
          type: string
        path:
          type: string
    WhoAmI:
      type: object
      description: Who the token of the request is.
      required:
      - auth
      properties:
        auth:
          type: boolean
          description: Whether the server runs with `--auth`.
        member:
          type:
          - string
          - 'null'
          description: The member's name (`instructor`, `student-01`, ...).
        role:
          oneOf:
          - $ref: '#/components/schemas/Role'
            description: '`admin`, `instructor` or `student`; null without `--auth`.'
          - type: 'null'
        workspace:
          type:
          - string
          - 'null'
          description: The workspace's id and name, for members.
        workspace_name:
          type:
          - string
          - 'null'
    WorkspaceCreated:
      allOf:
      - $ref: '#/components/schemas/WorkspaceView'
      - type: object
        required:
        - instructor_token
        - student_tokens
        properties:
          instructor_token:
            type: string
          student_tokens:
            type: array
            items:
              type: string
            description: One per student, in the order of `members` after `instructor`.
      description: A new workspace and its tokens, shown this once.
    WorkspaceList:
      type: object
      description: Every workspace.
      required:
      - workspaces
      properties:
        workspaces:
          type: array
          items:
            $ref: '#/components/schemas/WorkspaceView'
    WorkspaceRequest:
      type: object
      description: A workspace to create.
      required:
      - name
      - students
      properties:
        exercises:
          type:
          - array
          - 'null'
          items:
            type: string
          description: |-
            The lab exercises (of the server's `--presets`) the workspace offers, by name: its
            students see and submit only these. Omitted or null: every exercise.
        expires_in_days:
          type:
          - number
          - 'null'
          format: double
          description: 'Days after which the tokens stop working; omitted: never.'
        name:
          type: string
          description: A unique name, 1 to 64 letters, digits, `-` or `_`.
        quota:
          oneOf:
          - $ref: '#/components/schemas/Quota'
            description: |-
              The limits on each member; omitted fields take the defaults (max_running 1,
              max_queued 4, max_steps_per_job 100000000, max_samples_per_job 200001), null is none.
          - type: 'null'
        students:
          type: integer
          format: int32
          description: Students (1 to 500), each with a token of its own.
          minimum: 0
      additionalProperties: false
    WorkspaceView:
      type: object
      description: A workspace.
      required:
      - id
      - name
      - created_at
      - quota
      - members
      properties:
        created_at:
          type: string
        exercises:
          type:
          - array
          - 'null'
          items:
            type: string
          description: 'The lab exercises it offers; null: every exercise of the server.'
        expires_at:
          type:
          - string
          - 'null'
          description: 'When the tokens stop working; null: never.'
        id:
          type: string
        members:
          type: array
          items:
            type: string
          description: '`instructor`, then `student-01`, ...'
        name:
          type: string
        quota:
          $ref: '#/components/schemas/Quota'
tags:
- name: jobs
  description: Submit, follow, cancel and fetch simulation jobs
- name: presets
  description: The paper's examples as ready-made specs
- name: operations
  description: Health, metrics and the constants clients share
- name: workspaces
  description: 'Teaching labs (SPEC 6.6): workspaces, tokens, who is signed in'
