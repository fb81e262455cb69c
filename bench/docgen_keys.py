"""The unit and meaning of every configuration key, for bench/docgen.py.

Key paths are ``KIND.section.key`` (``mission.control.damping``); the items of a list of
mappings are ``KIND.key[].item``. A key the structs define but this table does not describe
fails tests/unit/test_docs_configuration.py, and so does a description of a key that is gone.
"""

from __future__ import annotations

INTROS: dict[str, str] = {
    "mission": "What the companion reads: the landmark ids, their home bearings, the camera's "
    "FOV, and the field, control, arrival, link and safety settings. Every key but "
    "`landmarks`, `home.bearings` and `fov_deg` has a default. `configs/missions/default.yaml` "
    "is the full example; `homing check MISSION.yaml` prints the derived values in force.",
    "world": "What the simulator reads (the companion never does): the truth (landmark "
    "positions, home, start), the camera and vehicle models, the mock autopilot and its "
    "endpoints. Only `landmarks`, `home` and `start` are required. The world's mission gets its "
    "`landmarks`, `home.bearings` and `fov_deg` from the truth. A `home` of two numbers makes a "
    "planar world (lockstep only).",
    "camera": "What `homing detect` reads: the frame source, the calibration, the markers, "
    "where the camera's attitude comes from, and the Zenoh endpoints. `source`, `calibration` "
    "and `markers.ids` are required. Paths are relative to the camera file. "
    "How-to: [detect.md](detect.md).",
    "bench": "What `homing bench` reads: worlds x seeded starts x conditions x controllers. "
    "Paths are relative to the bench file. Every controller of a (world, start, condition) "
    "gets the same noise seed.",
}

DESCRIPTIONS: dict[str, tuple[str, str]] = {
    # --- mission -------------------------------------------------------------------------
    "mission.landmarks": ("", "the landmark ids the camera pipeline reports, in order"),
    "mission.home": ("", "the home spot, as the camera saw it"),
    "mission.home.bearings": ("NED unit vector", "u_i*, the bearing to each landmark at home "
                              "(normalised when its norm is within 1 +- 0.05); `homing snapshot` "
                              "writes them"),
    "mission.fov_deg": ("deg", "phi_FOV, the camera cone's full apex angle, < 180"),
    "mission.field": ("", "the navigation field; the paper exactly is `{terminal: paper, "
                      "range_proxy: min, guard_margin: 0, tangential_gain: 1}`"),
    "mission.field.eps": ("cosine", "the bump / ramp width; `auto` is half the bound "
                          "min u_p*.u_q* - cos(phi_FOV), and a number must be below that bound"),
    "mission.field.terminal": ("", "`linear`: a saturated ramp; `paper`: the paper's cubic "
                               "bump b_eps"),
    "mission.field.range_proxy": ("", "which delta pulls toward the landmarks: `mean` over "
                                  "pairs, or `min`, the paper's argmin pair"),
    "mission.field.guard_margin": ("cosine", "the FOV guard (repel branch) starts at "
                                   "delta_min < -margin; 0 in the paper"),
    "mission.field.tangential_gain": ("", "c_t in g_t = min(1, c_t sqrt(1 - v.v*)); 1 is the "
                                      "paper's g_t"),
    "mission.field.guard": ("", "below the margin: `switch`, the guard's push alone (the "
                            "general form); `min`, the smaller of the pull and the push, "
                            "continuous where the pull repels, so a soft law does not rest on "
                            "the margin's boundary near home (|delta| = margin there, where no "
                            "arrival is declared); with the paper's options both are the paper"),
    "mission.control": ("", "the damped double integrator a = accel_gain f - damping v"),
    "mission.control.accel_gain": ("m/s^2 per unit field",
                                   "gain on the field; the shipped default mission flies 9 "
                                   "(with damping 2.2: under 2x the physical floor with the "
                                   "safety filter on, docs/benchmarks.md)"),
    "mission.control.damping": ("1/s", "lambda_0, on the reported velocity; the shipped default "
                                       "mission flies 2.2"),
    "mission.control.max_accel": ("m/s^2", "norm clamp of the acceleration setpoint"),
    "mission.control.max_speed": ("m/s", "above it the command only brakes"),
    "mission.control.rate_hz": ("Hz", "control and setpoint rate"),
    "mission.control.k_v": ("m/s", "k_v of the unicycle law (planar ground vehicles, "
                            "lockstep)"),
    "mission.control.k_w": ("1/s", "k_w of the unicycle law"),
    "mission.control.integral_time_s": ("s", "T_i of the integral action near home "
                                        "(a = accel_gain (f + I/T_i) - damping v); 0 turns it "
                                        "off; must exceed 1/damping"),
    "mission.control.integral_max_accel": ("m/s^2", "cap of the integral term"),
    "mission.control.integral_zone": ("unit field", "the integral runs while |f| is below "
                                      "this, with every landmark tracked"),
    "mission.control.gain_schedule": ("", "`range`: the gains follow the landmarks' range, "
                                      "accel_gain times s = clamp(r / schedule_range_m, "
                                      "schedule_min_scale, 1) (damping unchanged), r estimated "
                                      "from the bearings' motion parallax and the reported "
                                      "velocity, held while the vehicle moves slower than 3x "
                                      "`safety.velocity_error_m_s`; a stiff pair tuned for "
                                      "distant landmarks then stays stable close to them. "
                                      "`none`: the gains as written"),
    "mission.control.schedule_range_m": ("m", "r_ref of `gain_schedule: range`: at and beyond "
                                         "this range the written gains fly; closer, accel_gain "
                                         "shrinks in proportion"),
    "mission.control.schedule_min_scale": ("", "the floor of s for `gain_schedule: range`, in "
                                           "(0, 1]"),
    "mission.control.velocity_correction": ("", "`bearings`: estimate the reported velocity's "
                                            "error n from the bearings' rates (u_j' = -rho_j "
                                            "P_j w, rho_j the schedule's parallax inverse "
                                            "ranges; least squares over the tracked landmarks, "
                                            "low-passed, clamped) and send v_ref + n_hat "
                                            "(velocity setpoints) or damp on v - n_hat "
                                            "(acceleration setpoints); learns only with 2 or "
                                            "more learnt ranges and every direction seen. "
                                            "`none`: off"),
    "mission.control.correction_time_s": ("s", "time constant of the correction's low-pass"),
    "mission.control.correction_max": ("m/s", "the clamp on the correction's norm"),
    "mission.control.velocity_source": ("", "the velocity the law damps on and the arrival "
                                        "test's speed clause reads: `reported` (the "
                                        "autopilot's) or `bearings_inertial` (a Kalman filter "
                                        "per axis on [displacement from home, velocity, "
                                        "acceleration bias]: the displacement measured from "
                                        "the bearings through the schedule's parallax inverse "
                                        "ranges, the companion's own commanded acceleration "
                                        "as the input; the reported velocity wherever the "
                                        "filter does not run: ranges not learnt, away from "
                                        "home, no acceleration sent; the status's "
                                        "`velocity_source` says which). Needs "
                                        "`mavlink.setpoint: accel`; not with "
                                        "`velocity_correction`"),
    "mission.control.inertial_drag": ("1/s", "`bearings_inertial`'s model of the vehicle's "
                                      "linear drag under acceleration setpoints (PX4 SIH: "
                                      "about 1)"),
    "mission.control.inertial_lag_s": ("s", "`bearings_inertial`'s model of the autopilot's "
                                       "lag from commanded to achieved acceleration "
                                       "(first order)"),
    "mission.arrival": ("", "the bearing-only arrival test, held for `hold_s`"),
    "mission.arrival.max_angle_deg": ("deg", "angle(v, v*) below this"),
    "mission.arrival.max_delta": ("cosine", "max over pairs of |delta_ij| below this"),
    "mission.arrival.max_speed": ("m/s", "reported speed below this (the window's mean, and "
                                 "each tick's with `every_tick`)"),
    "mission.arrival.hold_s": ("s", "how long the test must hold"),
    "mission.arrival.then": ("", "after arrival: `hold` (LOITER / PX4 Hold), `land`, or "
                             "`none` (silent)"),
    "mission.arrival.smoothing": ("", "`window`: test the averages over the hold window; "
                                  "`none`: each instant"),
    "mission.arrival.still_now": ("", "also test stillness on the window's last third (its "
                                  "halves within a third of the thresholds); off by default"),
    "mission.arrival.every_tick": ("", "also the reported speed below `max_speed` at every "
                                   "tick of the window, not only its mean (default true; "
                                   "false among PX4's defaults, whose report walks). The "
                                   "inertial velocity (`control.velocity_source: "
                                   "bearings_inertial`) is tested at every tick either way, "
                                   "and a tick where it falls back on the report is not "
                                   "still"),
    "mission.arrival.speed_sigmas": ("sigma", "where the inertial velocity runs "
                                     "(`control.velocity_source: bearings_inertial`), every "
                                     "tick's speed is the filter's plus this many of its "
                                     "velocity 1-sigma: a speed the filter cannot rule out "
                                     "stays under `max_speed`; 0: the filter's speed alone"),
    "mission.arrival.corrected_speed": ("", "test the speed on the reported velocity minus "
                                        "the velocity correction's estimate of its error "
                                        "(with `control.velocity_correction: bearings`); off "
                                        "by default"),
    "mission.mavlink": ("", "the autopilot link"),
    "mission.mavlink.url": ("", "any pymavlink URL: `udpin:HOST:PORT`, `udpout:`, `tcp:`, "
                            "`/dev/ttyX,BAUD`"),
    "mission.mavlink.autopilot": ("", "`ardupilot` (GUIDED) or `px4` (OFFBOARD)"),
    "mission.mavlink.signing_key_file": ("", "MAVLink 2 signing key, 32 raw bytes or 64 hex "
                                         "digits; null: unsigned"),
    "mission.mavlink.type_mask": ("", "acceleration setpoints: 1087 holds the heading (yaw "
                                  "rate 0); 3135 lets ArduPilot turn the nose per "
                                  "WP_YAW_BEHAVIOR"),
    "mission.mavlink.source_system": ("", "the companion's MAVLink system id when no autopilot "
                                      "is known yet"),
    "mission.mavlink.setpoint": ("", "`accel`: acceleration setpoints; `velocity`: the law "
                                 "integrated into a velocity reference with the acceleration "
                                 "as feed-forward (mask 1031)"),
    "mission.zenoh": ("", "the Zenoh session the bearings arrive on"),
    "mission.zenoh.mode": ("", "`peer` or `client`"),
    "mission.zenoh.connect": ("", "Zenoh locators to connect to (`tcp/HOST:PORT`)"),
    "mission.zenoh.listen": ("", "Zenoh locators to listen on"),
    "mission.zenoh.bearings_key": ("", "key expression of the bearing messages"),
    "mission.zenoh.status_key": ("", "key expression the companion publishes its status on"),
    "mission.zenoh.tls": ("", "Zenoh TLS (docs/security.md); every endpoint must then be "
                  "`tls/HOST:PORT`; off when absent"),
    "mission.zenoh.tls.ca": ("", "PEM file of the certificate authority that signs every node's "
                     "certificate"),
    "mission.zenoh.tls.cert": ("", "PEM file of this node's certificate (its common name is "
                               "the node's name)"),
    "mission.zenoh.tls.key": ("", "PEM file of this node's private key (mode 0600)"),
    "mission.zenoh.tls.mutual": ("", "peers must show a certificate signed by `ca` (mutual TLS)"),
    "mission.zenoh.tls.verify_name": ("", "a connecting node checks the listener's certificate names "
                              "against the endpoint's host"),
    "mission.zenoh.auth": ("", "Zenoh user-password authentication; off when absent"),
    "mission.zenoh.auth.user": ("", "this node's user name"),
    "mission.zenoh.auth.password": ("", "this node's password"),
    "mission.zenoh.auth.dictionary_file": ("", "file of `user:password` lines: the peers this node admits"),
    "mission.zenoh.access_control": ("", "who may publish to this node; off when absent (docs/security.md)"),
    "mission.zenoh.access_control.bearings_from": ("", "names (certificate common name or user) "
                                           "allowed to publish bearings"),
    "mission.zenoh.access_control.status_from": ("", "names allowed to publish on the status key"),
    "mission.tracker": ("", "the per-landmark bearing filter"),
    "mission.tracker.noise_deg": ("deg", "expected bearing noise, 1 sigma"),
    "mission.tracker.hold_s": ("s", "keep a landmark through camera misses this long (counted from when "
                               "the frame that last carried it was received, so a late camera chain "
                               "does not eat it)"),
    "mission.tracker.engine": ("", "`stacked`: all landmarks in one batch of numpy "
                               "operations; `filterpy`: the same filter, one filterpy Kalman "
                               "step per landmark (the reference; imports SciPy at start-up)"),
    "mission.gimbal": ("", "pointing the camera (MAVLink gimbal v2)"),
    "mission.gimbal.enabled": ("", "point the camera at the landmarks"),
    "mission.gimbal.rate_hz": ("Hz", "gimbal command rate, at most 10"),
    "mission.gimbal.aim": ("", "`mean`: the mean bearing; `enclosing`: the centre of the "
                           "smallest cone holding every bearing"),
    "mission.gimbal.pan_tolerance_deg": ("deg", "with the vehicle's heading (ATTITUDE), how far "
                                         "the camera axis may be from the aim so that a "
                                         "pan-tilt mount's pan stays put and off its ends; the "
                                         "room the landmarks leave in the cone (less 3 deg) "
                                         "bounds it further; 0: the aim exactly"),
    "mission.gimbal.pan_range_deg": ("deg", "the mount's pan range [min, max], body frame "
                                     "(ArduPilot: MNT1_YAW_MIN, MNT1_YAW_MAX); the pan is kept "
                                     "5 deg inside it"),
    "mission.timeouts": ("", "what the companion waits for before it stops"),
    "mission.timeouts.bearings_s": ("s", "no fresh bearings this long: stop (zero velocity) "
                                    "and hold"),
    "mission.timeouts.autopilot_s": ("s", "no autopilot heartbeat this long: stop commanding"),
    "mission.timeouts.landmark_missing_s": ("s", "a mission landmark unseen this long while others "
                                          "are seen: a warning, a STATUSTEXT and a log event"),
    "mission.safety": ("", "the FOV safety filter between the law and the setpoint "
                       "([safety.md](safety.md))"),
    "mission.safety.enabled": ("", "`true`, `false`, or `auto`: on where `margin_deg` leaves "
                               "room at home (`homing check` says which)"),
    "mission.safety.margin_deg": ("deg", "keep every landmark this far inside the cone"),
    "mission.safety.constraint": ("", "`cone`: each landmark inside the gimbal-centred cone; "
                                  "`pairwise`: each pair below the FOV (the paper's model)"),
    "mission.safety.reaction_time_s": ("s", "the barrier's reaction time"),
    "mission.safety.gain_per_s": ("1/s", "barrier gain"),
    "mission.safety.recovery_gain_per_s": ("1/s", "gain back into the cone when a landmark is "
                                           "already past the margin"),
    "mission.safety.brake_share": ("", "share of max_accel the barrier counts on for braking, "
                                   "(0, 1]"),
    "mission.safety.smoothing_deg": ("deg", "smoothing of the enclosing-cone constraint"),
    "mission.safety.min_range_m": ("m", "lower clamp of the parallax range estimate"),
    "mission.safety.max_range_m": ("m", "upper clamp of the parallax range estimate"),
    "mission.safety.initial_range_m": ("m", "a new landmark's range before parallax is "
                                       "measured"),
    "mission.safety.velocity_error_m_s": ("m/s", "the reported velocity's error the barrier "
                                          "allows for"),
    # --- world ---------------------------------------------------------------------------
    "world.landmarks": ("m, NED", "landmark id -> true position"),
    "world.home": ("m, NED", "the home spot (2 numbers: a planar world)"),
    "world.start": ("m, NED", "where the vehicle starts"),
    "world.start_velocity": ("m/s, NED", "the start velocity; null: at rest"),
    "world.mission": ("", "the companion's mission file, relative to the world file; null: "
                      "`configs/missions/default.yaml`"),
    "world.camera": ("", "the bearing camera model"),
    "world.camera.fov_deg": ("deg", "full apex angle of the camera cone, < 180 (also the "
                             "mission's fov_deg)"),
    "world.camera.rate_hz": ("Hz", "frame rate"),
    "world.camera.noise_deg": ("deg", "per-axis angular noise, 1 sigma"),
    "world.camera.dropout": ("probability", "chance a landmark is missed in a frame"),
    "world.camera.latency_ms": ("ms", "capture to publication delay"),
    "world.camera.false_rate": ("per frame", "spurious detections per frame (a random id of "
                                "the landmark set)"),
    "world.camera.render": ("", "render images instead of bearings (`homing sim --camera "
                            "render`); null: not configured"),
    "world.camera.render.width": ("px", "image width"),
    "world.camera.render.height": ("px", "image height"),
    "world.camera.render.marker_size_m": ("m", "the rendered markers' black-square edge"),
    "world.camera.render.exposure_ms": ("ms", "exposure time (motion blur)"),
    "world.camera.render.focal_px": ("px", "focal length; null: from fov_deg over the short "
                                     "side"),
    "world.camera.render.dist_coeffs": ("", "OpenCV distortion k1 k2 p1 p2 k3"),
    "world.camera.render.noise_grey": ("grey levels", "pixel noise, 1 sigma"),
    "world.camera.render.encoding": ("", "`mono8` or `jpeg` images on Zenoh"),
    "world.camera.render.jpeg_quality": ("", "JPEG quality, 1-100"),
    "world.camera.render.dictionary": ("", "marker dictionary (`apriltag_36h11`, ArUco "
                                       "families)"),
    "world.camera.render.marker_ids": ("", "landmark id -> marker id; null: 0, 1, ... in "
                                       "landmark order"),
    "world.camera.render.facing": ("", "`up`: flat markers (ground, post tops); `home`: "
                                   "vertical, facing home"),
    "world.camera.render.background": ("", "`texture` or `flat` ground"),
    "world.camera.render.image_key": ("", "Zenoh key of the images"),
    "world.vehicle": ("", "the vehicle model and the autopilot's errors"),
    "world.vehicle.accel_tau_s": ("s", "first-order lag of the achieved acceleration"),
    "world.vehicle.max_accel": ("m/s^2", "the vehicle's acceleration limit"),
    "world.vehicle.drag": ("1/s", "linear drag"),
    "world.vehicle.wind": ("m/s, NED", "steady wind"),
    "world.vehicle.gust": ("m/s", "gusts, 1 sigma"),
    "world.vehicle.velocity_noise": ("m/s", "white noise on the reported velocity"),
    "world.vehicle.velocity_bias_m_s": ("m/s", "the velocity estimate's constant bias: a "
                                        "magnitude (seeded direction) or a 3-vector"),
    "world.vehicle.velocity_bias_walk_m_s": ("m/s", "1 sigma of a slow random walk of the bias"),
    "world.vehicle.velocity_bias_tau_s": ("s", "time constant of that walk"),
    "world.vehicle.accel_scale": ("", "achieved acceleration = accel_scale x command + offset"),
    "world.vehicle.accel_offset_m_s2": ("m/s^2", "that offset: a magnitude (seeded direction) "
                                        "or a 3-vector"),
    "world.vehicle.model": ("", "`multicopter`, or `unicycle` (planar worlds, lockstep only)"),
    "world.vehicle.position_report_offset_m": ("m, NED", "the mock reports positions shifted "
                                               "by this (a test that the law never reads them)"),
    "world.mavlink": ("", "the mock autopilot's MAVLink endpoint"),
    "world.mavlink.url": ("", "pymavlink URL the mock serves the companion on"),
    "world.mavlink.flavour": ("", "`ardupilot` or `px4` behaviour"),
    "world.autopilot": ("", "where the mock behaves like the real autopilots rather than an "
                        "ideal one"),
    "world.autopilot.ekf_ready_s": ("s", "arming is refused before this"),
    "world.autopilot.boot_mode_reset_s": ("s", "on a ground start, this long after the first "
                                          "MAVLink frame the mode resets to STABILIZE; null: "
                                          "never"),
    "world.autopilot.offboard_loss_action": ("", "PX4 flavour: the mode after COM_OF_LOSS_T "
                                             "without setpoints (`rtl`, `hold`, `land`)"),
    "world.autopilot.origin": ("deg, deg, m AMSL", "latitude, longitude and altitude of the "
                               "local NED origin"),
    "world.zenoh": ("", "the camera simulator's Zenoh session"),
    "world.zenoh.listen": ("", "Zenoh locators it listens on"),
    "world.zenoh.connect": ("", "Zenoh locators it connects to"),
    "world.zenoh.tls": ("", "Zenoh TLS (docs/security.md); every endpoint must then be "
                  "`tls/HOST:PORT`; off when absent"),
    "world.zenoh.tls.ca": ("", "PEM file of the certificate authority that signs every node's "
                     "certificate"),
    "world.zenoh.tls.cert": ("", "PEM file of this node's certificate (its common name is the node's name)"),
    "world.zenoh.tls.key": ("", "PEM file of this node's private key (mode 0600)"),
    "world.zenoh.tls.mutual": ("", "peers must show a certificate signed by `ca` (mutual TLS)"),
    "world.zenoh.tls.verify_name": ("", "a connecting node checks the listener's certificate names "
                              "against the endpoint's host"),
    "world.zenoh.auth": ("", "Zenoh user-password authentication; off when absent"),
    "world.zenoh.auth.user": ("", "this node's user name"),
    "world.zenoh.auth.password": ("", "this node's password"),
    "world.zenoh.auth.dictionary_file": ("", "file of `user:password` lines: the peers this node admits"),
    "world.start_airborne": ("", "true: airborne at start, armed, in GUIDED (OFFBOARD); "
                             "false: disarmed on the ground"),
    "world.max_time_s": ("s", "episode length limit"),
    "world.arrival_radius_m": ("m", "truth-based success: within this of home, under 0.2 m/s, "
                               "for 1 s"),
    "world.faults": ("", "faults injected into the running simulator"),
    "world.faults[].kind": ("", "`camera_off`, `occlude` (a landmark), `link_cut` (MAVLink "
                            "both ways), `mode` (the pilot switches away and back), `reboot` "
                            "(the autopilot silent for `duration_s`, then a fresh boot: "
                            "sequence numbers, boot time, message intervals and mode reset, "
                            "GUIDED refused until `autopilot.ekf_ready_s` after it), "
                            "`zenoh_restart` (the camera's Zenoh session closed for "
                            "`duration_s`, then reopened), `reposition` (the vehicle put at "
                            "rest at `position`, the camera on the landmarks)"),
    "world.faults[].at_s": ("s", "when the fault starts"),
    "world.faults[].duration_s": ("s", "how long it lasts"),
    "world.faults[].landmark": ("", "`occlude`: the landmark id"),
    "world.faults[].mode": ("", "`mode`: the mode the pilot selects"),
    "world.faults[].position": ("m", "`reposition`: where the vehicle is put, NED"),
    "world.seed": ("", "seed of the camera and vehicle noise (`--seed` overrides it)"),
    # --- camera --------------------------------------------------------------------------
    "camera.source": ("", "a V4L2 device (`/dev/video0`), a device index, a video file, an "
                      "`rtsp://` URL, a GStreamer pipeline ending in appsink, or `zenoh:KEY`"),
    "camera.calibration": ("", "a calibration file, or the calibration inline"),
    "camera.calibration.file": ("", "OpenCV FileStorage or ROS camera_info file, relative to "
                                "the camera file"),
    "camera.calibration.format": ("", "`auto`, `opencv` or `ros`"),
    "camera.calibration.model": ("", "force `pinhole` or `fisheye`; null: from the file"),
    "camera.calibration.width": ("px", "inline: image width"),
    "camera.calibration.height": ("px", "inline: image height"),
    "camera.calibration.camera_matrix": ("px", "inline: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]"),
    "camera.calibration.dist_coeffs": ("", "inline: distortion coefficients"),
    "camera.markers": ("", "the printed markers"),
    "camera.markers.ids": ("", "marker id -> the mission's landmark id"),
    "camera.markers.dictionary": ("", "`apriltag_36h11` or another OpenCV ArUco family"),
    "camera.markers.size_m": ("m", "the printed black square's edge (for the record: a "
                              "bearing needs no size)"),
    "camera.markers.refine": ("", "corner refinement: `contour`, `subpix`, `apriltag` or "
                              "`none`"),
    "camera.markers.min_corner_sigma_px": ("px", "floor of the corner noise behind each "
                                           "bearing's sigma_deg"),
    "camera.source_latency_ms": ("ms", "live sources without a driver timestamp: capture = "
                                 "read time - this"),
    "camera.realtime": ("", "video files: play at their frame rate (false: as fast as they "
                        "decode)"),
    "camera.attitude": ("", "where the camera's attitude at capture comes from"),
    "camera.attitude.source": ("", "`gimbal` (GIMBAL_DEVICE_ATTITUDE_STATUS), `mount` (fixed), "
                               "`frame` (simulator truth, tests)"),
    "camera.attitude.mavlink_url": ("", "the MAVLink endpoint the attitude arrives on (a "
                                    "router port)"),
    "camera.attitude.fallback": ("", "`mount`: use the fixed mount while the gimbal is silent; "
                                 "`none`"),
    "camera.attitude.max_age_s": ("s", "an attitude further than this from the capture time "
                                  "is not used"),
    "camera.attitude.sigma_deg": ("deg", "the attitude's uncertainty, added to each sigma_deg"),
    "camera.attitude.request_hz": ("Hz", "the attitude message rate asked for"),
    "camera.attitude.signing_key_file": ("", "MAVLink 2 signing key of the attitude link (32 "
                                         "bytes, `homing keygen`): where the autopilot signs, "
                                         "its requests are taken and unsigned frames ignored"),
    "camera.attitude.gimbal_frame": ("", "`horizon`: the gimbal's roll and pitch from the horizon "
                                     "(the MAVLink definition); `body`: its angles relative to the "
                                     "airframe (ArduPilot's servo mount, MNT1_TYPE 1), composed "
                                     "with ATTITUDE"),
    "camera.attitude.servo_slew_deg_s": ("deg/s", "a servo gimbal without feedback (with "
                                         "`gimbal_frame: body`): the report is the demanded angles "
                                         "and the servos turn at most this fast; the detector "
                                         "predicts where they are at each frame; null: at once"),
    "camera.attitude.servo_delay_ms": ("ms", "... and each servo starts this long after its "
                                       "demand changes; 0 with a null slew: no servo model"),
    "camera.mount": ("", "a fixed mount's angles; null: none"),
    "camera.mount.frame": ("", "`body` (to the vehicle) or `earth`"),
    "camera.mount.roll_deg": ("deg", "camera roll, FRD"),
    "camera.mount.pitch_deg": ("deg", "camera pitch, FRD (-90: straight down)"),
    "camera.mount.yaw_deg": ("deg", "camera yaw, FRD"),
    "camera.publish_frame": ("", "`camera` (with q_ned_camera) or `ned` bearings"),
    "camera.zenoh": ("", "the Zenoh session it publishes on"),
    "camera.zenoh.mode": ("", "`peer` or `client`"),
    "camera.zenoh.connect": ("", "Zenoh locators to connect to"),
    "camera.zenoh.listen": ("", "Zenoh locators to listen on"),
    "camera.zenoh.bearings_key": ("", "key of the bearing messages (the mission's)"),
    "camera.zenoh.status_key": ("", "key of `homing detect`'s status"),
    "camera.zenoh.status_hz": ("Hz", "status rate"),
    "camera.zenoh.tls": ("", "Zenoh TLS (docs/security.md); every endpoint must then be "
                  "`tls/HOST:PORT`; off when absent"),
    "camera.zenoh.tls.ca": ("", "PEM file of the certificate authority that signs every node's "
                     "certificate"),
    "camera.zenoh.tls.cert": ("", "PEM file of this node's certificate (its common name is the node's name)"),
    "camera.zenoh.tls.key": ("", "PEM file of this node's private key (mode 0600)"),
    "camera.zenoh.tls.mutual": ("", "peers must show a certificate signed by `ca` (mutual TLS)"),
    "camera.zenoh.tls.verify_name": ("", "a connecting node checks the listener's certificate names "
                              "against the endpoint's host"),
    "camera.zenoh.auth": ("", "Zenoh user-password authentication; off when absent"),
    "camera.zenoh.auth.user": ("", "this node's user name"),
    "camera.zenoh.auth.password": ("", "this node's password"),
    "camera.zenoh.auth.dictionary_file": ("", "file of `user:password` lines: the peers this node admits"),
    # --- bench ---------------------------------------------------------------------------
    "bench.worlds": ("", "world files"),
    "bench.controllers": ("", "field presets and peer laws to compare (`mission`, `paper`, "
                          "`robust`, `robust+safety`, ...)"),
    "bench.starts": ("", "seeded random starts per world"),
    "bench.start_seed": ("", "seed of the starts"),
    "bench.min_dist_m": ("m", "least start distance from home"),
    "bench.max_dist_m": ("m", "greatest start distance from home"),
    "bench.margin_deg": ("deg", "every landmark this far inside the cone at the start"),
    "bench.noise_deg": ("deg", "camera noise conditions, 1 sigma per axis"),
    "bench.dropout": ("probability", "camera dropout conditions"),
    "bench.seed": ("", "base of the episodes' noise seeds"),
    "bench.max_time_s": ("s", "override every world's max_time_s; null: the worlds'"),
    "bench.bearing_filter": ("", "`tracker` (the companion's) or `hold` (hold-last, "
                             "ablation)"),
    "bench.tracker_engine": ("", "`mission` (the worlds' tracker.engine), `filterpy` or "
                             "`stacked`"),
    "bench.vehicle_errors": ("", "the worlds' autopilot errors on (true), off (false), or both"),
    "bench.error_profile": ("", "a named autopilot error profile (`ardupilot`, `px4`: "
                            "sim/lockstep/error_profiles.py) in place of every world's vehicle "
                            "errors; null: the worlds' own"),
    "bench.mission": ("", "a mission file every world flies instead of its own (landmarks, home "
                      "bearings and fov_deg from the world's truth); null: each world's"),
    "bench.random_worlds": ("", "add this many seeded random worlds"),
    "bench.random_world_seed": ("", "their first seed"),
    "bench.edge_deg": ("deg", "[lo, hi]: starts whose worst landmark is lo-hi inside the cone's "
                       "edge, instead of margin_deg"),
    "bench.start_speed_m_s": ("m/s", "[lo, hi]: each start's speed, uniform"),
    "bench.start_directions": ("", "`widening` (toward the FOV obstacle set) and/or `random`"),
    "bench.recoverability": ("", "label each start recoverable or not"),
    "bench.recoverable_margin_deg": ("deg", "recoverable: a witness history clears the cone's "
                                     "edge by this"),
    "bench.recoverability_aim": ("", "the witness camera aimed at the `mean` bearing or the "
                                 "`enclosing` centre"),
    "bench.recoverability_camera": ("", "`truth`: the witness on true bearings; `tracked`: "
                                    "also flown through the companion's camera, per episode"),
}
