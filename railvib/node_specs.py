"""Parameters of every railvib node: name → (type, default, description); default None = required.

The nodes declare exactly these; ``railvib up`` validates a campaign's ``params`` against them
before starting anything. Parameters ending in ``_file`` are paths, resolved relative to the
campaign file.
"""
from types import MappingProxyType

NODE_PARAMETERS = MappingProxyType({
    "sensor_driver": {
        "sensors_file": (str, None, "config/sensors/*.yaml of this device"),
        "diagnostics_period_s": (float, 0.5, "period of /diagnostics [s]"),
        "exit_when_done": (bool, True, "a finished file replay ends the node (exit code 0)"),
        "state_path": (str, "", "file replays and sim worlds: keep the position in this JSON file and resume there "
                                "after a restart (empty: no persistence)"),
    },
    "comparator": {
        "line": (int, 2, "DIN 4150-3 building line 1 | 2 | 3"),
        "location": (str, "foundation", "DIN 4150-3 location: foundation | top_floor | floor_slab"),
        "duration": (str, "short_term", "DIN 4150-3 duration: short_term | long_term"),
        "area": (str, "residential", "DIN 4150-2 area: industrial | commercial | mixed | residential | special"),
        "period": (str, "day", "DIN 4150-2 period of the live thresholds: day | night | clock (the period of the "
                               "local clock in time_zone at the sample time: a 24 h campaign judges nights as nights)"),
        "time_zone": (str, "UTC", "IANA time zone of the DIN 4150-2 day (06-22) and night (22-06) periods, "
                                  "e.g. Europe/Berlin"),
        "holidays": (list, [], "ISO dates weighted like Sundays in the rest hours (DIN 4150-2 general rules)"),
        "source": (str, "surface_tram", "DIN 4150-2 rules: general | rail | surface_tram"),
        "warning_fraction": (float, 0.8, "fraction of a limit that starts a WARNING"),
        "clear_fraction": (float, 0.7, "an episode clears below this fraction of the warning threshold"),
        "hold_s": (float, 2.0, "... held for this long [s]"),
        "metrics_period_s": (float, 1.0, "period of /railvib/metrics in sample time [s]"),
        "interval_s": (float, 60.0, "interval records on /railvib/intervals: maxima per axis (PPV, frequency at the "
                                    "peak, KB_Fmax, VdB) every N s of sample time, 5 s to 20 min"),
        "alarm_levels": (str, "", "DIN 4150-3 alarm levels, fractions of the guideline value, increasing, e.g. "
                                  "0.5,0.8,1.0 (below 1: WARNING, from 1: ALARM; empty: warning_fraction,1.0)"),
        "alarm_min_duration_s": (float, 0.0, "time a level must be exceeded before it fires [s], 0 to 60"),
        "alarm_overrides": (list, [], "per-sensor levels: <sensor_id>=<levels>[;min_duration_s=<s>], e.g. "
                                      "geo_top=0.5,0.8,1.0"),
        "sensors_files": (list, [], "sensors files (config/sensors/*.yaml) of the campaign: each sensor's location "
                                    "and vertical_axis (DIN 4150-3 per axis); empty: the chunk's location, z vertical"),
        "din45672_2": (bool, True, "DIN 45672-2 values of every passage (T1/T2/T3, v_E, L_vE, third octaves)"),
        "working_range": (str, "railway", "DIN 45669-1 working range of the DIN 45672-2 values: railway (4-315 Hz, "
                                          "needs fs >= 630 Hz) | building (1-80 Hz)"),
        "indicative_kb": (bool, True, "below 200 Hz (>= 50 Hz) an indicative KB_F, flagged 'indicative (fs < 200 Hz)'"),
        "indicative_kb_alarms": (bool, False, "an indicative KB_F raises DIN 4150-2 alarms too (default: it is "
                                              "reported in metrics and passages, never alarmed)"),
        "preview": (bool, True, "publish VibrationPreview on /railvib/preview/<id> once per chunk"),
        "snapshot_pre_s": (float, 0.0, "event snapshots: seconds before an alarm or a passage onset (0 and "
                                       "snapshot_post_s 0: off)"),
        "snapshot_post_s": (float, 0.0, "... seconds after it"),
        "snapshot_on": (str, "alarm,passage", "what triggers a snapshot: alarm (severity ALARM), passage, or both"),
        "snapshots_dir": (str, "", "where snapshot bags go (empty: <repo>/bags/<campaign>/snapshots)"),
        "onset_kb": (float, 0.1, "KB_F that starts a passage"),
        "onset_ppv_mm_s": (float, 0.3, "|v| that starts a passage [mm/s]"),
        "passage_hold_s": (float, 2.0, "quiet time that ends a passage [s]"),
        "sensors": (list, [], "expected sensor ids (empty: every sensor topic that appears)"),
        "vehicles": (list, [], "vehicle ids (config/vehicles) to identify passages by their axle layout (empty: all)"),
        "estimate_speed": (bool, True, "estimate speed and vehicle of each passage from its axle-impact train"),
        "nominal_speed_kmh": (float, 0.0, "fallback speed when there is no estimate [km/h] (0: none, NaN in the event)"),
        "site_file": (str, "", "site YAML (config/sites): compare each passage with its prediction from /railvib/forces"),
        "prediction_rate_hz": (float, 2048.0, "rate the predicted velocity is evaluated at [Hz]"),
        "interval_samples": (int, 96, "Monte Carlo samples of each predicted passage's interval (0: none; "
                                      "simulated in one background process, about 10 s a passage)"),
        "interval_confidence": (float, 0.9, "confidence of the predicted interval, in (0, 1)"),
        "defect_watch_passages": (int, 0, "with a site: invert the defect height every N measured passages of a "
                                          "day and warn when it grows (0: off)"),
        "defect_action_height_mm": (float, 0.0, "... and when it exceeds this height [mm] (0: none)"),
        "defect_state_path": (str, "", "... keeping the dated estimates in this JSON-lines file (empty: memory)"),
        "silence_timeout_s": (float, 1.0, "a sensor without chunks for this long is reported [s]"),
        "campaign": (str, "railvib", "campaign name, prefix of passage ids"),
    },
    "recorder": {
        "campaign": (str, "railvib", "bag folder bags/<campaign>/<UTC start time>/"),
        "bags_dir": (str, "", "where bags go (empty: <repo>/bags)"),
        "resume_within_s": (float, 3600.0, "continue the campaign's latest bag if an earlier recorder did not close "
                                           "it and wrote to it less than this long ago [s] (0: always a new bag)"),
        "late_s": (float, 0.25, "a message received this long after it was published (history) is logged at "
                               "its publish time [s]"),
        "retry_period_s": (float, 5.0, "a recorder that cannot write tries again this often [s]"),
        "split_size_mb": (float, 512.0, "start a new MCAP file after this size [MiB]"),
        "split_duration_s": (float, 3600.0, "start a new MCAP file after this duration [s]"),
        "sync_period_s": (float, 0.5, "close the chunk, flush and fsync at least this often [s]"),
        "topics": (list, [], "topics to record (empty: all railvib topics, /diagnostics, /rosout)"),
    },
    "simulator": {
        "vehicle": (str, "t2006", "vehicle for passages that do not name one (config/vehicles)"),
        "track": (str, "ballasted", "track parameter set (config/tracks)"),
        "speed_kmh": (float, 30.0, "speed for passages without a known speed [km/h]"),
        "defect_type": (str, "pulse", "defect for passages that do not name one"),
        "defect_height_mm": (float, 1.0, "its height [mm]"),
        "defect_length_mm": (float, 5.0, "its length [mm]"),
        "defect_id": (str, "", "its id (config/defects)"),
        "output_rate_hz": (float, 4096.0, "sample rate of the published force histories [Hz]"),
        "cache_size": (int, 64, "results kept, by (vehicle, track, speed, defect)"),
        "use_detected": (bool, True, "predict also for passages the comparator detected"),
        "site_file": (str, "", "config/sites/*.yaml: receivers and mobilities; predicts their velocity too"),
        "error_hold_s": (float, 60.0, "a failed request keeps /diagnostics in ERROR until the next good one or "
                                      "for this long [s]"),
    },
    "view": {
        "host": (str, "127.0.0.1", "address the live view listens on (beyond the loopback, e.g. 0.0.0.0, it needs a token)"),
        "port": (int, 8080, "TCP port of the live view (0: any free port, printed)"),
        "token": (str, "", "every HTTP and WebSocket request must carry it (?token= or header X-Railvib-Token); "
                           "required beyond the loopback; at least 8 of A-Z a-z 0-9 - . _ ~"),
        "history_s": (float, 600.0, "metrics kept and plotted per sensor [s of sample time]"),
        "waveform_s": (float, 30.0, "decimated waveform (preview) kept per sensor [s of sample time]"),
    },
})

#: module of each node type (run as ``python -m <module>``)
NODE_MODULES = MappingProxyType({"sensor_driver": "nodes.sensor_driver", "comparator": "nodes.comparator",
                                 "recorder": "nodes.recorder", "simulator": "nodes.simulator",
                                 "view": "nodes.view"})
