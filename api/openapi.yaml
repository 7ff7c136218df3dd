openapi: 3.0.3
info:
  title: robotd API
  version: "1"
  description: |
    The REST API of robotd (the two-wheeled robot's daemon). Reads are open on the listen address;
    every command except the e-stop needs `Authorization: Bearer <token>`. Request decoders are
    strict: unknown keys, wrong types, missing fields, non-finite or out-of-range numbers are 400.
    Bodies over 16 KiB are 413. Every error carries the Error body. WebSocket: see api/websocket.md
    (`GET /api/v1/stream`).
servers:
  - url: http://127.0.0.1:8080/api/v1
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  schemas:
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message]
          properties:
            code:
              type: string
              enum: [bad_request, unauthorized, not_found, method_not_allowed, conflict,
                     payload_too_large, too_many_requests, internal, unavailable]
            message: {type: string}
    Pose:
      type: object
      required: [x, y, z, yaw, qx, qy, qz, qw]
      properties:
        x: {type: number, description: m}
        y: {type: number, description: m}
        z: {type: number, description: m}
        yaw: {type: number, description: 'rad, in (-pi, pi]'}
        qx: {type: number}
        qy: {type: number}
        qz: {type: number}
        qw: {type: number}
    RobotState:
      type: object
      required: [stamp, pose, velocity, tracking, slip, estop, command_source, drives, goal, mode,
                 battery, map_name]
      properties:
        stamp: {type: number, description: s}
        pose: {$ref: '#/components/schemas/Pose'}
        velocity:
          type: object
          required: [linear_mps, angular_radps]
          properties:
            linear_mps: {type: number}
            angular_radps: {type: number}
        tracking: {type: string, enum: [initializing, tracking, lost, relocalized]}
        slip:
          type: object
          required: [factor, slipping]
          properties:
            factor: {type: number}
            slipping: {type: boolean}
        estop: {type: boolean}
        command_source: {type: string, enum: [none, goal, teleop, estop]}
        drives:
          type: array
          items:
            type: object
            required: [name, state, fault]
            properties:
              name: {type: string}
              state: {type: string}
              fault: {type: string}
        goal:
          type: object
          nullable: true
          required: [id, status, distance_remaining_m, eta_s]
          properties:
            id: {type: string}
            status: {$ref: '#/components/schemas/GoalStatus'}
            distance_remaining_m: {type: number, nullable: true}
            eta_s: {type: number, nullable: true}
        mode: {type: integer, minimum: 0, maximum: 8, description: Open-RMF RobotMode}
        battery: {type: number, nullable: true, minimum: 0, maximum: 1}
        map_name: {type: string}
        ground_truth: {$ref: '#/components/schemas/Pose'}
    GoalStatus:
      type: string
      enum: [accepted, active, succeeded, aborted, canceled]
    TeleopCommand:
      type: object
      additionalProperties: false
      required: [linear_mps, angular_radps]
      properties:
        linear_mps: {type: number, minimum: -5, maximum: 5}
        angular_radps: {type: number, minimum: -10, maximum: 10}
    TeleopResult:
      type: object
      properties:
        linear_mps: {type: number, description: what the wheels were given (after clamping)}
        angular_radps: {type: number}
        source: {type: string, enum: [none, goal, teleop, estop]}
        clamped: {type: boolean}
    GoalRequest:
      type: object
      additionalProperties: false
      required: [x, y, yaw]
      properties:
        x: {type: number, minimum: -10000, maximum: 10000}
        y: {type: number, minimum: -10000, maximum: 10000}
        yaw: {type: number, minimum: -6.283185307179586, maximum: 6.283185307179586}
    Goal:
      type: object
      required: [id, x, y, yaw, status, reason, accepted_at, updated_at]
      properties:
        id: {type: string, example: g-1}
        x: {type: number}
        y: {type: number}
        yaw: {type: number}
        status: {$ref: '#/components/schemas/GoalStatus'}
        reason:
          type: string
          description: why it was refused, aborted or canceled; empty otherwise
        accepted_at: {type: number}
        updated_at: {type: number}
        distance_remaining_m: {type: number, nullable: true, description: 'along the planned path (m); null before the first plan'}
        eta_s: {type: number, nullable: true, description: 'distance remaining / expected speed (s)'}
    Map:
      type: object
      required: [version, grid, path, obstacles]
      properties:
        version: {type: integer, description: grows with every integrated depth frame}
        grid:
          type: object
          required: [resolution_m, origin_x_m, origin_y_m, width, height, encoding, cells]
          properties:
            resolution_m: {type: number}
            origin_x_m: {type: number, description: world x of the corner of cell (0, 0)}
            origin_y_m: {type: number}
            width: {type: integer, description: cells along x}
            height: {type: integer, description: cells along y}
            encoding: {type: string, enum: [base64-int8]}
            cells: {type: string, description: 'width*height signed bytes, row-major from y = origin (index iy*width+ix): -1 unknown, 0 free .. 100 occupied; base64'}
        path:
          type: array
          description: the global path being followed (world x, y in m)
          items: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
        obstacles:
          type: array
          items:
            type: object
            properties:
              x: {type: number}
              y: {type: number}
              vx: {type: number}
              vy: {type: number}
              radius_m: {type: number}
              moving: {type: boolean}
    TrajectoryPoint:
      type: object
      required: [seq, t, x, y, z, yaw]
      properties:
        seq: {type: integer}
        t: {type: number}
        x: {type: number}
        y: {type: number}
        z: {type: number}
        yaw: {type: number}
    LoopEvent:
      description: >-
        a loop-closure correction (WebSocket "events" channel, type "loop"): a verified loop, a
        relocalization, or the first anchor in a map loaded with slam.load_map. The estimated
        trajectory was re-expressed with it before the event went out.
      type: object
      required: [seq, kind, t, match_t, inliers, cue, shift_m, yaw_change_rad, trajectory_revision]
      properties:
        seq: {type: integer}
        kind: {type: string, enum: [loop, relocalization, map_localized]}
        t: {type: number, description: stamp of the keyframe (or frame) that recognized the place (s)}
        match_t: {type: number, description: "stamp of the matched keyframe (s; a loaded map's: that run's clock)"}
        inliers: {type: integer, description: geometric verification inliers}
        cue: {type: string, enum: [orb, depth, floor], description: "what recognized the place: ORB features (PnP), the depth's shape (ICP) or the floor's texture (bird's-eye image alignment)"}
        shift_m: {type: number, description: how far the live pose moved with the correction (m)}
        yaw_change_rad: {type: number, description: its heading change (rad)}
        trajectory_revision: {type: integer, description: "the estimated trajectory's revision after the correction"}
    SlipPoint:
      type: object
      required: [seq, t, factor, slipping]
      properties:
        seq: {type: integer}
        t: {type: number}
        factor: {type: number}
        slipping: {type: boolean}
        yaw_rate_diff_radps: {type: number, nullable: true, description: 'encoder minus gyro yaw rate (rad/s); null when the pipeline does not compare them'}
    SeriesEnvelope:
      type: object
      required: [first_seq, last_seq, truncated, more, points]
      properties:
        first_seq: {type: integer, description: oldest seq retained (0 when empty)}
        last_seq: {type: integer, description: newest seq; the next `since`}
        truncated: {type: boolean, description: asked-for points were already dropped; re-read from 0}
        more: {type: boolean, description: cut at 10000 points; read again from the last point's seq}
  responses:
    BadRequest:
      description: malformed JSON, wrong type, out-of-range number, NaN, unknown or missing field
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
    Unauthorized:
      description: missing or wrong bearer token
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
    NotFound:
      description: unknown route or goal id
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
    MethodNotAllowed:
      description: known route, wrong method (the Allow header lists the right ones)
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
    Conflict:
      description: cannot apply now (e-stop latched, goal already ended)
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
    PayloadTooLarge:
      description: body over 16 KiB
      content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
  parameters:
    Since:
      name: since
      in: query
      required: false
      schema: {type: integer, minimum: 0, default: 0}
      description: return the points with seq > since
paths:
  /health:
    get:
      summary: liveness
      responses:
        '200':
          description: ok
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: {type: string, enum: [ok]}
                  version: {type: string}
                  simulation: {type: boolean}
                  uptime_s: {type: number}
  /state:
    get:
      summary: the latest robot state
      responses:
        '200':
          description: ok
          content: {application/json: {schema: {$ref: '#/components/schemas/RobotState'}}}
  /trajectory:
    get:
      summary: trajectory points after `since` (incremental)
      parameters:
        - $ref: '#/components/parameters/Since'
        - name: kind
          in: query
          required: false
          schema: {type: string, enum: [estimated, ground_truth], default: estimated}
      responses:
        '200':
          description: ok
          content:
            application/json:
              schema:
                allOf:
                  - $ref: '#/components/schemas/SeriesEnvelope'
                  - type: object
                    properties:
                      kind: {type: string, enum: [estimated, ground_truth]}
                      revision:
                        type: integer
                        description: >-
                          bumped each time the server rewrote retained points in place (a
                          loop-closure correction of the estimated trajectory; seqs are kept).
                          A client holding points of another revision re-reads from since=0.
                      points: {type: array, items: {$ref: '#/components/schemas/TrajectoryPoint'}}
        '400': {$ref: '#/components/responses/BadRequest'}
  /slip:
    get:
      summary: slip points after `since` (incremental)
      parameters:
        - $ref: '#/components/parameters/Since'
      responses:
        '200':
          description: ok
          content:
            application/json:
              schema:
                allOf:
                  - $ref: '#/components/schemas/SeriesEnvelope'
                  - type: object
                    properties:
                      points: {type: array, items: {$ref: '#/components/schemas/SlipPoint'}}
        '400': {$ref: '#/components/responses/BadRequest'}
  /teleop:
    post:
      summary: drive (deadman; send at 10 Hz or more while held)
      security: [{bearer: []}]
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: '#/components/schemas/TeleopCommand'}}}
      responses:
        '200':
          description: handed to the wheels
          content: {application/json: {schema: {$ref: '#/components/schemas/TeleopResult'}}}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '409': {$ref: '#/components/responses/Conflict'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}
  /goals:
    post:
      summary: a navigation goal (preempts the previous one)
      security: [{bearer: []}]
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: '#/components/schemas/GoalRequest'}}}
      responses:
        '202':
          description: accepted
          headers:
            Location: {schema: {type: string}}
          content: {application/json: {schema: {$ref: '#/components/schemas/Goal'}}}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '409': {$ref: '#/components/responses/Conflict'}
        '413': {$ref: '#/components/responses/PayloadTooLarge'}
  /goals/{id}:
    parameters:
      - name: id
        in: path
        required: true
        schema: {type: string}
    get:
      summary: a goal (the last 100 are kept)
      responses:
        '200':
          description: ok
          content: {application/json: {schema: {$ref: '#/components/schemas/Goal'}}}
        '404': {$ref: '#/components/responses/NotFound'}
    delete:
      summary: cancel a goal
      security: [{bearer: []}]
      responses:
        '200':
          description: canceled
          content: {application/json: {schema: {$ref: '#/components/schemas/Goal'}}}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
        '409': {$ref: '#/components/responses/Conflict'}
  /map:
    get:
      summary: the navigator's occupancy grid, planned path and tracked obstacles (docs/api.md)
      responses:
        '200':
          description: ok
          content: {application/json: {schema: {$ref: '#/components/schemas/Map'}}}
        '404': {$ref: '#/components/responses/NotFound'}
  /estop:
    post:
      summary: latch the e-stop (no token needed)
      responses:
        '200':
          description: latched
          content:
            application/json:
              schema: {type: object, properties: {estop: {type: boolean, enum: [true]}}}
  /estop/release:
    post:
      summary: release the e-stop latch (wheels stay at zero until a new command)
      security: [{bearer: []}]
      responses:
        '200':
          description: released
          content:
            application/json:
              schema: {type: object, properties: {estop: {type: boolean, enum: [false]}}}
        '401': {$ref: '#/components/responses/Unauthorized'}
  /slam/reset:
    post:
      summary: reset the SLAM engine
      security: [{bearer: []}]
      responses:
        '202':
          description: forwarded to the engine
          content:
            application/json:
              schema: {type: object, properties: {accepted: {type: boolean}}}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '503':
          description: no SLAM engine attached (code `unavailable`)
          content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
  /slam/map/save:
    post:
      summary: >-
        write the loop closure's map to the configured slam.save_map now, while the pipeline runs
        (a consistent snapshot; temporary file and rename); no request body (the path is never the
        client's)
      security: [{bearer: []}]
      responses:
        '200':
          description: written
          content:
            application/json:
              schema:
                type: object
                required: [path, keyframes, bytes, milliseconds]
                properties:
                  path: {type: string, description: the configured slam.save_map}
                  keyframes: {type: integer, description: keyframes in the file (a loaded map's included)}
                  bytes: {type: integer, description: file size}
                  milliseconds: {type: number, description: snapshot and writing (wall)}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '409':
          description: loop closure off, no slam.save_map configured, no keyframes yet, or not running
          content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
        '500':
          description: the file cannot be written (the message names the cause)
          content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
        '503':
          description: no SLAM engine attached (code `unavailable`)
          content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
  /metrics:
    get:
      summary: Prometheus text format
      responses:
        '200':
          description: ok
          content: {text/plain: {schema: {type: string}}}
  /openapi.yaml:
    get:
      summary: this document
      responses:
        '200':
          description: ok
          content: {application/yaml: {schema: {type: string}}}
  /stream:
    get:
      summary: WebSocket upgrade (messages in api/websocket.md); Origin checked (403)
      responses:
        '101': {description: switching protocols}
        '400': {$ref: '#/components/responses/BadRequest'}
        '403':
          description: Origin not allowed
          content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}
