/* tinyq program — the table of subcommands. Add a line here when adding a cmd_<name>.c. */
#include "cli.h"

#include "cmds.h"

const tq_cmd tq_cmds[] = {
    /* CMD-TABLE: one line per subcommand, keep alphabetical */
    {"bench", tq_cmd_bench, "run a benchmark (nn, env, ...)"},
    {"eval", tq_cmd_eval, "evaluate a model: greedy episodes on seeded tracks (scores)"},
    {"export", tq_cmd_export, "write a network as int8/float32 safetensors or a C header"},
    {"infer", tq_cmd_infer, "print Q-values and greedy actions of a network (safetensors)"},
    {"learn", tq_cmd_learn, "fixed-point DQN learn steps on recorded transitions (the M4 training firmware's twin)"},
    {"plot", tq_cmd_plot, "draw the score, loss and filter pictures of a training run (PNG)"},
    {"report", tq_cmd_report, "print the memory map of the reference network"},
    {"rollout", tq_cmd_rollout, "replay CarRacing actions, print the trajectory (CSV)"},
    {"select", tq_cmd_select, "choose the best of many models by validation tracks in stages"},
    {"track", tq_cmd_track, "print the CarRacing track of a seed (CSV)"},
    {"train", tq_cmd_train, "train the DQN agent on CarRacing (log, model, checkpoint)"},
    {0, 0, 0},
};
