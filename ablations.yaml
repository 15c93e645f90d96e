# Obstacle-avoidance diagnosis (issue 10). `neuroplan ablate [NAME...]` (or `make ablations`) trains
# one TM from scratch per setting and executes it in Cfg mode on `episodes` fixed obstacle setups of
# the TM test set; results: reports/metrics/ablations/<name>.json (+ MLflow), tabulated by the report.
# `params:` overrides params.yaml (any section); `d3_limit`: train on the first n D3 trajectories
# (shards are pure functions of their index, so that is the D3 of size n); `group`: a learning curve.
# Settings run before tm.keep_best became the default (true) ended each phase on its last epoch;
# the expert-consistency group says keep_best: false to compare with them.
# A variant's own encoding (TM5A: `obstacle_input: line`) wins over `tm.obstacle_input`; set it under
# `variants:` to change it.
# Since 2026-12-25 a collision term (w_col > 0) scores every step against the query's box; settings
# with one that were measured before read the TM's own predicted box slots (their results say so in
# the report's `collision_box=predicted`; rerun them at commit cba1e22 to reproduce those numbers).
# The `_q` settings measured the anchored term then (an ablation key `query_box`, now the rule).
episodes: 200
settings:
  tm5_margin0.02:
    variant: TM5
    params: {planner: {margin: 0.02}}
    group: margin
  tm5_margin0.06:
    variant: TM5
    params: {planner: {margin: 0.06}}
    d3_limit: 1200
    group: d3_scale (margin 0.06, fixed steps)
  tm5_margin0.10:
    variant: TM5
    params: {planner: {margin: 0.10}}
    group: margin
  # Data scale at a fixed number of gradient steps (80 epochs of 1,200 trajectories): supervised
  # epochs are not cheap on 2 cores (~150 trajectories/s for 2x256), so the curve holds compute fixed.
  tm5_m06_n2400:
    variant: TM5
    params: {planner: {margin: 0.06}, variants: {TM5: {supervised_epochs: 40}}}
    d3_limit: 2400
    group: d3_scale (margin 0.06, fixed steps)
  tm5_m06_n3600:
    variant: TM5
    params: {planner: {margin: 0.06}, variants: {TM5: {supervised_epochs: 27}}}
    d3_limit: 3600
    group: d3_scale (margin 0.06, fixed steps)
  # Self-supervised (rectification only uses D3's queries, so the expert's margin does not matter).
  tm1_rectify:
    variant: TM1
    group: self_supervised
  tm1_no_stop_gradient:
    variant: TM1
    params: {tm: {stop_gradient: false}}
    group: self_supervised
  tm6_wcol1:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80, w_col: 1.0}}}  # 80: the default when run
    group: self_supervised
  tm6_wcol5:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80, w_col: 5.0}}}  # 80: the default when run
    group: self_supervised
  # Model input: the box's rotation matrix beside its quaternion (its corners become linear in the input).
  tm5_m06_matrix:
    variant: TM5
    params: {planner: {margin: 0.06}, tm: {obstacle_input: matrix}}
    d3_limit: 1200
    group: inputs
  tm1_matrix:
    variant: TM1
    params: {tm: {obstacle_input: matrix}}
    group: inputs
  # Run-to-run spread of the best setting: the same params, another training seed.
  tm5_margin0.10_seed1:
    variant: TM5
    params: {planner: {margin: 0.10}, tm: {seed: 1}}
    group: margin
  # Expert consistency: RRT-Connect passes the box on a random side and 60 shortcut attempts leave
  # detours, so the same setup's expert paths differ by a median 8 cm between seeds (EE, worst point);
  # a regression model learns their average. Best of 4 plans (the shortest) and/or 200 shortcuts.
  tm5_expert_c1:
    variant: TM5
    params: {tm: {keep_best: false}}
    group: expert consistency
  tm5_expert_c4:
    variant: TM5
    params: {planner: {candidates: 4}, tm: {keep_best: false}}
    group: expert consistency
  tm5_expert_s200:
    variant: TM5
    params: {planner: {shortcut_iterations: 200}, tm: {keep_best: false}}
    group: expert consistency
  tm5_expert_c4_s200:
    variant: TM5
    params: {planner: {candidates: 4, shortcut_iterations: 200}, tm: {keep_best: false}}
    group: expert consistency
  # The supervised val loss oscillates late in training (0.003-0.0045); the last epoch's weights
  # are one draw from that. Keep the best-validation epoch instead.
  tm5_keep_best:
    variant: TM5
    params: {tm: {keep_best: true}}
    group: expert consistency
  # TM3's priors (even spacing, no sharp angles, short paths) all pull towards the straight line,
  # and TM3 keeps them at full weight through rectification: its plans stay within 2e-5 rad of
  # uniform straight steps (reports/plots/tm/TM3_rectify.csv). The paper: the priors make the
  # model "first learn geometrically meaningful trajectories before rectification becomes the main
  # objective". So: the same prior phase, then rectification with the priors scaled down or off.
  tm3_prior_scale0.1:
    variant: TM3
    params: {variants: {TM3: {rectify_prior_scale: 0.1}}}
    group: priors (TM3)
  tm3_prior_scale0:
    variant: TM3
    params: {variants: {TM3: {rectify_prior_scale: 0.0}}}
    group: priors (TM3)
  # The obstacle input at the current defaults (margin 0.10 expert, best-validation weights).
  tm5_matrix:
    variant: TM5
    params: {tm: {obstacle_input: matrix}}
    group: inputs
  # Run-to-run spread of the default TM5 (best-validation weights): another training seed.
  tm5_keep_best_seed1:
    variant: TM5
    params: {tm: {keep_best: true, seed: 1}}
    group: expert consistency
  # Parameterisation and loss weights of the small self-supervised model (TM1 1x64, 80 rectify epochs).
  tm1_lr3e-4:
    variant: TM1
    params: {tm: {lr: 0.0003}}
    group: parameterisation (TM1)
  tm1_d128:
    variant: TM1
    params: {variants: {TM1: {d_gru: 128}}}
    group: parameterisation (TM1)
  tm1_wgoal1:
    variant: TM1
    params: {tm: {w_goal: 1.0}}
    group: parameterisation (TM1)
  # The reference point of the parameterisation group: TM1 as the default profile has it.
  tm1_default:
    variant: TM1
    group: parameterisation (TM1)
  # The margin trend beyond the default: does a wider expert funnel keep lowering the supervised c%?
  tm5_margin0.14:
    variant: TM5
    params: {planner: {margin: 0.14}}
    group: margin
  tm5_margin0.14_seed1:
    variant: TM5
    params: {planner: {margin: 0.14}, tm: {seed: 1}}
    group: margin
  # Output parameterisation: theta / EE heads as a residual on the start->goal line (default) or
  # the values themselves (tm.output: plain), against tm1_default and tm5_margin0.14.
  tm1_plain:
    variant: TM1
    params: {tm: {output: plain}}
    group: parameterisation (TM1)
  tm5_plain_margin0.14:
    variant: TM5
    params: {planner: {margin: 0.14}, tm: {output: plain}}
    group: parameterisation (TM5)
  # TM6 on the margin-0.14 run's D3 and TM test set (the pipeline's TM6 got c 29.5 / m 59.5 there,
  # 18.0 / 71.0 on the b9f8369 run's): its spread, the collision weight and the epochs. They ran
  # when TM6's default was 80 rectify epochs (their JSON records no override); the settings now pin
  # the 80 so that a rerun trains what was measured.
  tm6_default:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80}}}
    group: TM6 (margin-0.14 data)
  tm6_seed1:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80}}, tm: {seed: 1}}
    group: TM6 (margin-0.14 data)
  tm6_wcol10:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80, w_col: 10.0}}}
    group: TM6 (margin-0.14 data)
  tm6_rect160:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 160}}}
    group: TM6 (margin-0.14 data)
  tm6_wcol2.5:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80, w_col: 2.5}}}
    group: TM6 (margin-0.14 data)
  tm6_lr2e-3:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 80}}, tm: {lr: 0.002}}
    group: TM6 (margin-0.14 data)
  tm6_rect160_seed1:
    variant: TM6
    params: {variants: {TM6: {rectify_epochs: 160}}, tm: {seed: 1}}
    group: TM6 (margin-0.14 data)
  # TM6's validation loss was still falling at 160 epochs; does TM1's regime gain the same way?
  tm1_rect160:
    variant: TM1
    params: {variants: {TM1: {rectify_epochs: 160}}}
    group: parameterisation (TM1)
  # Run-to-run spread of a rectified d_gru-256 TM: the pipeline's TM2 went from c 49.0 to 76.5 %
  # between two CPUs on the same data (docs/EXPERIMENTS.md); two more training seeds on one machine.
  tm2_seed1:
    variant: TM2
    params: {tm: {seed: 1}}
    group: TM2 spread (default data)
  tm2_seed2:
    variant: TM2
    params: {tm: {seed: 2}}
    group: TM2 spread (default data)
  # Does a TM use the box's pose? (issue 26; docs/EXPERIMENTS.md "Box anywhere".) TM5's supervised
  # regime with the small GRU of TM1/TM6 (1x64: the cheapest TM, so several seeds fit on 2 cores),
  # trained on the "anywhere" family (scene.obstacle_placement) or the paper's, each seed tested on
  # both families with the true box, another episode's and none (report: "Pose use over seeds").
  any_s_quat:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, variants: {TM5: {n_gru: 1, d_gru: 64}}}
    d3_limit: 600
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: box anywhere (TM5 1x64)
  any_s_line:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}, variants: {TM5: {n_gru: 1, d_gru: 64}}}
    d3_limit: 600
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: box anywhere (TM5 1x64)
  mid_s_quat:
    variant: TM5
    params: {variants: {TM5: {n_gru: 1, d_gru: 64}}}
    d3_limit: 600
    seeds: [0]
    test: [midpoint, anywhere]
    group: box anywhere (TM5 1x64)
  mid_s_line:
    variant: TM5
    params: {tm: {obstacle_input: line}, variants: {TM5: {n_gru: 1, d_gru: 64}}}
    d3_limit: 600
    seeds: [0]
    test: [midpoint, anywhere]
    group: box anywhere (TM5 1x64)
  # Issue 27: the rectification that keeps the joints and the contact head (data/models/contact, trained
  # by neuroplan.training.contact on D3's queries). TM1-style: 1x64 GRU, rectification only. Tracking
  # in training: at most 2 FM steps per waypoint (each is an FM call; 20 took ~28 s per batch on 2 busy
  # cores) and 20 epochs (what the session's time allowed on 2 busy cores; TM1 has 80).
  tm1_fm_track:
    variant: TM1
    params: {variants: {TM1: {rectification: fm_track, track_repeats: 2, rectify_epochs: 20}}}
    seeds: [0]
    test: [midpoint]
    group: signal (issue 27)
  tm1_contact_track:
    variant: TM1
    params: {variants: {TM1: {rectification: contact_track, track_repeats: 2, rectify_epochs: 20}}}
    seeds: [0]
    test: [midpoint]
    group: signal (issue 27)
  tm1_contact_track_wcol:
    variant: TM1
    params: {variants: {TM1: {rectification: contact_track, track_repeats: 2, rectify_epochs: 20, collision_head: contact, w_col: 5.0}}}
    seeds: [0]
    test: [midpoint]
    group: signal (issue 27)
  # TM6's regime with the contact head as its collision term (TM6's default 160 epochs), one seed:
  # does a head that marks only real contact make the TM read the box (tm6_seeds is the FM head)?
  # Set up, not yet run (the pipeline's data/models/contact is the head it loads).
  tm6_contact:
    variant: TM6
    params: {variants: {TM6: {collision_head: contact}}}
    seeds: [0]
    test: [midpoint, anywhere]
    group: signal (issue 27)
  tm1_contact_kin:
    variant: TM1
    params: {variants: {TM1: {rectification: contact_kin, track_repeats: 2, rectify_epochs: 20}}}
    seeds: [0]
    test: [midpoint]
    group: signal (issue 27)
  # Is the small TM under-trained, or too small? 4x the gradient steps; TM5's own 2x256 width.
  any_s_line_e320:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}, variants: {TM5: {n_gru: 1, d_gru: 64, supervised_epochs: 320}}}
    d3_limit: 600
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  any_l_line:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}}
    d3_limit: 600
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  # The pipeline's TM5A (2x256, quat, 1,200 anywhere trajectories, 80 epochs) with the `line`
  # encoding: with any_l_line (600) a data point, and beside TM5A the encoding at equal data.
  any_l_line_1200:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}}
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  # Issue 27, TM4-style (supervised, then rectified): does the new signal keep a supervised start?
  # (The paper's recursive target drags it down: the pipeline's TM4.) The same seed gives the same
  # supervised phase in a pair of settings, so each rectified TM is compared with exactly its own start.
  # First at 1x64: 20 supervised epochs do not learn the detour (c 84 %), so that start says nothing.
  tm4s_sup:
    variant: TM4
    params: {variants: {TM4: {n_gru: 1, d_gru: 64, supervised_epochs: 20, rectify_epochs: 0}}}
    seeds: [0, 1, 2]
    test: [midpoint]
    group: supervised start (issue 27)
  # TM4 itself (2x256, its 20 supervised epochs), then 5 rectification epochs (TM4 has 60): what fits
  # beside the pipeline on 2 cores.
  tm4_sup:
    variant: TM4
    params: {variants: {TM4: {rectify_epochs: 0}}}
    seeds: [0, 1, 2]
    test: [midpoint]
    group: supervised start (issue 27)
  tm4_contact_kin:
    variant: TM4
    params: {variants: {TM4: {rectify_epochs: 5, rectification: contact_kin, track_repeats: 2}}}
    seeds: [0, 1, 2]
    test: [midpoint]
    group: supervised start (issue 27)
  # keep_best (the default) ends the rectification on its best validation epoch, and epoch 0 (the
  # start itself) is a candidate: with it tm4_contact_kin returned the unchanged start in 2 of 3 seeds.
  # Without it, what 5 epochs of the new target do to the start.
  tm4_contact_kin_last:
    variant: TM4
    params: {tm: {keep_best: false}, variants: {TM4: {rectify_epochs: 5, rectification: contact_kin, track_repeats: 2}}}
    seeds: [0, 1, 2]
    test: [midpoint]
    group: supervised start (issue 27)
  # What the TM4 runs point to: the contact head's collision term on top of the new target, from the
  # same supervised start (TM6-style), without keep_best. Measured: c 76.0 %, m 8.2 % (3 seeds).
  tm4_contact_kin_wcol:
    variant: TM4
    params: {tm: {keep_best: false}, variants: {TM4: {rectify_epochs: 5, rectification: contact_kin, track_repeats: 2, collision_head: contact, w_col: 5.0}}}
    seeds: [0, 1, 2]
    test: [midpoint]
    group: supervised start (issue 27)
  # Issue 26, the D3-size curve of the `line` TM on `anywhere` (600 -> 1,200 took c from 34.0 to
  # 20.8 %, each at 80 epochs): twice the data at the same 80 epochs. Its D3's first 1,200 are the
  # pipeline's own (shards are pure functions of their index). One seed: the 2x256 TM at 2,400
  # trajectories x 80 epochs is ~40 CPU-minutes a seed, what fitted beside the default run.
  any_l_line_2400:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}}
    d3_limit: 2400
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  # Its seeds 1 and 2, run beside the others once seed 0 had finished (a seed's training does not
  # depend on which seeds run with it): with any_l_line_2400, three seeds.
  any_l_line_2400_s12:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}}
    d3_limit: 2400
    seeds: [1, 2]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  # Issue 27: the best self-supervised regime (TM6: the paper's rectification + the FM collision head,
  # 160 epochs, the default) over three training seeds, on both families.
  tm6_seeds:
    variant: TM6
    seeds: [0, 1, 2]
    test: [midpoint, anywhere]
    group: signal (issue 27)
  # The default run's TM6A (TM6 trained on `anywhere`) was the best self-supervised TM on both
  # families (midpoint c 8.5 / m 87.5, one training): its spread over seeds. Measured: midpoint
  # c 11.8 (SD 1.3) / m 83.0, anywhere 18.2 / 74.5; seeds 1 and 2 byte-identical to tm6a_s12's.
  tm6a_seeds:
    variant: TM6A
    seeds: [0, 1, 2]
    test: [midpoint, anywhere]
    group: signal (issue 27)
  # Its seeds 1 and 2 alone (beside the pipeline's seed-0 TM6A, trained with other thread counts):
  # what fitted in the session's last minutes.
  tm6a_s12:
    variant: TM6A
    seeds: [1, 2]
    test: [midpoint, anywhere]
    group: signal (issue 27)
  # Issue 26, the next point of the D3-size curve (600 / 1,200 / 2,400 gave c 34.0 / 20.8 / 15.8 %):
  # 4,800 trajectories, the size the issue names, at the same 80 epochs (twice the steps of 2,400).
  any_l_line_4800:
    variant: TM5
    params: {scene: {obstacle_placement: anywhere}, tm: {obstacle_input: line}}
    d3_limit: 4800
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: box anywhere (scale)
  # Issue 26's self-supervised pose gap: TM6A (TM6 trained on `anywhere`) with the contact head, which
  # marks real contact (0.01 along expert paths, 0.99 along colliding lines), as its collision term.
  tm6a_contact:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact}}}
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: c 74.0 / m 20.0 on `anywhere`, the wrong box no different (73.5): the contact head as the
  # collision term wrecks TM6A as it wrecked tm4_contact_kin_wcol. Is TM6A's small GRU the limit? The
  # 1x64 GRU could not use the pose even supervised (any_s_line, c 86.8 % where 2x256 got 34.0 %):
  # TM6A's regime (FM head, 160 epochs) with TM5's 2x256 GRU and the `line` encoding, one seed.
  # Measured: c 17.0 / m 76.0; another episode's box c 20.0 / m 56.5 (it moves with the box, not off it).
  tm6a_l_line:
    variant: TM6A
    params: {variants: {TM6A: {n_gru: 2, d_gru: 256, obstacle_input: line}}}
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Issue 26's self-supervised pose gap, a collision term with a direction: the distance head
  # (neuroplan/models/distance.py: the sphere model's signed box distance, radii fitted to PyBullet's
  # distances of the robot's own configurations) as TM6A's collision head, p = sigmoid((3 cm - d)/2 cm).
  # Needs <models>/distance (`neuroplan train-distance --d3 data/d3/anywhere --out <models>/distance`).
  tm6a_distance:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact}}}
    contact_model: distance
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured (3 seeds): anywhere c 18.0 (SD 5.6) / m 76.8, another episode's box c 25.5 / m 53.0 (gap
  # +7.5, tm6a_seeds +0.8); midpoint 13.2 / 80.0. The term with a direction makes TM6A read the pose.
  # Issue 26's supervised c <= 10: the best supervised TM (any_l_line_4800: c 15.2, m 84.7) then a
  # few epochs with the distance head's collision term. `one_step` is the rectified target that keeps
  # the proposal's joints (it moves a line ~0.8 cm), so the loss is mostly "stay, but out of the box".
  # The same seed gives the same supervised phase as any_l_line_4800's: each seed is compared with its
  # own start.
  any_l_line_4800_dist1:
    variant: TM5
    params:
      scene: {obstacle_placement: anywhere}
      tm: {obstacle_input: line}
      variants: {TM5: {rectify_epochs: 10, rectification: one_step, w_col: 1.0, collision_head: contact}}
    contact_model: distance
    d3_limit: 4800
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (collision term)
  # Measured: c 95.5 / m 4.5 on `anywhere`: the TM lowered the term by moving the box in its own
  # predicted states (nothing in rectification anchors those slots; TM6 and TM6A move theirs by
  # 8.8 cm on average). The `_q` settings: the same experiments with the term anchored to the
  # query's box (then an ablation key, now the rule: rerun today, this one equals `_distq1`).
  any_l_line_4800_distq1:
    variant: TM5
    params:
      scene: {obstacle_placement: anywhere}
      tm: {obstacle_input: line}
      variants: {TM5: {rectify_epochs: 10, rectification: one_step, w_col: 1.0, collision_head: contact}}
    contact_model: distance
    d3_limit: 4800
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (collision term)
  tm6a_distance_q:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact}}}
    contact_model: distance
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: c 7.0 (SD 5.6) / m 3.0 on `anywhere` (another episode's box c 21.7: +14.7): anchored,
  # the soft cost also charges approaching a goal a few cm from the box, and plans stop short.
  # The hinge cost: zero beyond the 2 cm clearance, linear inside it (`train-distance --cost hinge`).
  tm6a_hinge_q:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured (1 seed): anywhere c 1.5 / m 71.5, another episode's box c 7.0 / m 44.0; midpoint
  # 4.0 / 77.5. Its seeds 0, 1, 2 (seed 0 again: the anchoring moved into the loss, the same floats?):
  tm6a_hinge_q3:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact}}}
    contact_model: distance_hinge
    seeds: [0, 1, 2]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: seed 0 gave tm6a_hinge_q's numbers to the episode (the anchoring moved into the loss,
  # the same floats). Anywhere c 3.0 (SD 1.8) / m 70.0 (SD 16.3), another episode's box c 12.2 /
  # m 39.2; midpoint 3.2 / 74.0. Best epochs 149, 103, 149 of 160. Does m still rise with epochs,
  # and does a lighter term trade c for m? (one seed each)
  tm6a_hinge_e320:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact, rectify_epochs: 320}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: anywhere c 1.5 / m 69.5 (best epoch 295 of 320), midpoint 2.0 / 75.5: seed 0 at 160
  # epochs had 1.5 / 71.5, so twice the epochs did not raise m.
  tm6a_hinge_w2:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact, w_col: 2.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured (seed 0): anywhere c 2.0 / m 90.5 (another episode's box c 4.5 / m 75.5), midpoint
  # 1.0 / 95.0; best epoch 154 of 160.
  # Its seeds 1 and 2 (a seed's training does not depend on which seeds run with it): with
  # tm6a_hinge_w2, three seeds.
  tm6a_hinge_w2_s12:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact, w_col: 2.0}}}
    contact_model: distance_hinge
    seeds: [1, 2]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: seed 1 anywhere c 6.5 / m 42.5 (best epoch 82), seed 2 2.5 / 95.0 (148). The three
  # seeds: anywhere c 3.7 (SD 2.5) / m 76.0 (SD 29.1), another episode's box c 9.8 / m 54.8;
  # midpoint 3.0 / 78.2 (SD 28.3).
  # Measured (anchored, w_col 1): c 1.5 / m 29.0 on `anywhere` (another episode's box c 31.0: +29.5),
  # best rectification epoch 1 of 10: the term now moves the robot, so far that plans stop reaching.
  # A tenth of the weight, so that the term and the joint-keeping target are of one size (~0.007).
  any_l_line_4800_distq01:
    variant: TM5
    params:
      scene: {obstacle_placement: anywhere}
      tm: {obstacle_input: line}
      variants: {TM5: {rectify_epochs: 10, rectification: one_step, w_col: 0.1, collision_head: contact}}
    contact_model: distance
    d3_limit: 4800
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (collision term)
  # Measured: best rectification epoch 0, so the supervised start came back (c 14.5 / m 85.5).
  # Issue 27 item 4: the paper's regimes with the new signal (the anchored hinge distance term,
  # w_col 5 as TM6's). TM6's regime (TM1's 1x64, rectification only, 160 epochs) on the paper's
  # family, three seeds: the midpoint target (c <= 15 / m >= 80) with the new signal.
  tm6_hinge:
    variant: TM6
    params: {variants: {TM6: {collision_head: contact}}}
    contact_model: distance_hinge
    seeds: [0, 1, 2]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 1.3 (SD 1.3) / m 39.3 (SD 28.4; 13.0, 35.5, 69.5), another episode's box
  # c 13.7 / m 25.5; anywhere 7.8 / 15.8. Trained on the paper's family the hinge term stops plans
  # short; TM6A's regime trained on `anywhere` reaches more on `midpoint` (74.0).
  # TM1 itself (80 epochs) with the term, on each family.
  tm1_hinge:
    variant: TM1
    params: {variants: {TM1: {collision_head: contact, w_col: 5.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 3.0 / m 0.5 (another episode's box c 13.0 / m 2.0), anywhere 12.5 / 0.0;
  # best epoch 49 of 80: in TM1's 80 epochs the term wins and no plan reaches the goal.
  tm1a_hinge:
    variant: TM1
    params: {variants: {TM1: {collision_head: contact, w_col: 5.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 2.5 / m 8.0, midpoint 4.0 / 13.0; best epoch 63 of 80.
  # Issue 26 / 27, TM4-style on `anywhere`: the supervised `line` TM (any_l_line_2400's seed 0, so
  # the same supervised phase: c 12.0 / m 88.0) then 10 epochs of one-step rectification with the
  # anchored hinge term (w_col 5 as TM6's). The soft term at w_col 1 took its m to 29 % (distq1).
  any_l_line_2400_hingeq:
    variant: TM5
    params:
      scene: {obstacle_placement: anywhere}
      tm: {obstacle_input: line}
      variants: {TM5: {rectify_epochs: 10, rectification: one_step, w_col: 5.0, collision_head: contact}}
    contact_model: distance_hinge
    d3_limit: 2400
    seeds: [0]
    test: [anywhere, midpoint]
    group: box anywhere (collision term)
  # Measured: best rectification epoch 0 (validation 0.022 at the start, 0.046-0.194 after every
  # epoch), so keep_best returned the start (c 12.0 / m 88.0, another episode's box c 45.0).
  # The weight curve's next point (one seed).
  tm6a_hinge_w1:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured (seed 0): anywhere c 1.5 / m 96.5 (another episode's box c 4.5 / m 86.0), midpoint
  # 2.0 / 96.0; best epoch 114. Seed 0 over w_col 5, 2, 1: m 71.5, 90.5, 96.5 on `anywhere`.
  tm6a_hinge_w1_s12:
    variant: TM6A
    params: {variants: {TM6A: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [1, 2]
    test: [anywhere, midpoint]
    group: signal (issue 27)
  # Measured: seed 1 anywhere c 2.5 / m 93.5, midpoint 4.5 / 93.0; seed 2 2.0 / 90.0, 2.0 / 91.0.
  # With seed 0 (the report's row `tm6a_hinge_w1 + tm6a_hinge_w1_s12`): anywhere c 2.0 / m 93.3,
  # midpoint c 2.8 / m 93.3, another episode's box on anywhere c 6.5 / m 80.0.
  # Issue 27 item 4: the paper's regimes with the new signal (the anchored hinge term at w_col 1,
  # TM6A's best weight), trained on `anywhere`; TM6's regime trained on the paper's family.
  tm6_hinge_w1:
    variant: TM6
    params: {variants: {TM6: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  tm1a_hinge_w1:
    variant: TM1
    params: {variants: {TM1: {collision_head: contact, w_col: 1.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 3.5 / m 92.0 (another episode's box c 5.5 / m 81.5), midpoint 3.5 / 92.5;
  # best epoch 80 of 80. At w_col 5 (tm1a_hinge) the same regime reached in 8.0 %: the weight, not
  # TM1's 80 epochs, kept it from reaching.
  tm2a_hinge_w1:
    variant: TM2
    params: {variants: {TM2: {collision_head: contact, w_col: 1.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 1.5 / m 93.0 (another episode's box c 5.5 / m 79.5), midpoint 2.0 / 93.0;
  # best epoch 36 of 80. The paper's TM2 (no term, midpoint): 76.5 / 23.5 in Table 2.
  tm3a_hinge_w1:
    variant: TM3
    params: {variants: {TM3: {collision_head: contact, w_col: 1.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 1.0 / m 96.0 (another episode's box c 4.5 / m 88.5), midpoint 1.5 / 95.5
  # (the paper's TM3: 16.5 / 82.0); best rectification epoch 59 of 60.
  tm3a_hinge_w1_s12:
    variant: TM3
    params: {variants: {TM3: {collision_head: contact, w_col: 1.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [1, 2]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: seed 1 anywhere c 1.5 / m 95.5, midpoint 3.5 / 94.0; seed 2 2.0 / 93.5, 2.0 / 94.0.
  # The three seeds: anywhere c 1.5 / m 95.0, midpoint c 2.3 / m 94.5 (the paper's TM3 16.5 / 82.0).
  # The same regimes trained on the paper's family.
  tm1_hinge_w1:
    variant: TM1
    params: {variants: {TM1: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 2.0 / m 72.5 (another episode's box c 10.5 / m 37.5), anywhere 18.5 / 29.0;
  # best epoch 74 of 80. Trained on `anywhere` the same regime reaches more on midpoint (92.5).
  tm2_hinge_w1:
    variant: TM2
    params: {variants: {TM2: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 1.5 / m 68.0 (another episode's box 7.5 / 50.5), anywhere 22.5 / 46.5;
  # best epoch 19 of 80 (the validation loss's pick).
  tm3_hinge_w1:
    variant: TM3
    params: {variants: {TM3: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 0.5 / m 96.0 (another episode's box 1.0 / 84.0), anywhere 26.0 / 66.0.
  tm4_hinge_w1:
    variant: TM4
    params: {variants: {TM4: {collision_head: contact, w_col: 1.0}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [midpoint, anywhere]
    group: new signal (issue 27)
  # Measured: midpoint c 0.5 / m 84.5 (another episode's box 2.5 / 84.5), anywhere 16.0 / 59.5;
  # best rectification epoch 7 of 60.
  # TM4's regime (20 supervised epochs, then 60 of rectification with the term) and its start: the
  # same 20 supervised epochs, no rectification (the TM4-style target compares the two).
  tm4a_hinge_w1:
    variant: TM4
    params: {variants: {TM4: {collision_head: contact, w_col: 1.0, family: anywhere}}}
    contact_model: distance_hinge
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 0.5 / m 97.0 (another episode's box 4.0 / 91.5), midpoint 2.5 / 92.5;
  # its start (tm4a_start, the same 20 supervised epochs) 57.5 / 42.0 and 38.5 / 61.5.
  tm4a_start:
    variant: TM4
    params: {variants: {TM4: {rectify_epochs: 0, family: anywhere}}}
    seeds: [0]
    test: [anywhere, midpoint]
    group: new signal (issue 27)
  # Measured: anywhere c 57.5 / m 42.0 (another episode's box 60.0 / 40.0), midpoint 38.5 / 61.5:
  # 20 supervised epochs of the 2 x 256 TM (TM5A reaches 23.0 / 76.5 after 80, with `line`).
