/* tinyq program — prototypes of the subcommand entry points (one per cmd_<name>.c). */
#ifndef TINYQ_CMDS_H
#define TINYQ_CMDS_H

/* CMD-PROTOS: one line per subcommand */
int tq_cmd_infer(int argc, char **argv);
int tq_cmd_bench(int argc, char **argv);
int tq_cmd_track(int argc, char **argv);
int tq_cmd_rollout(int argc, char **argv);
int tq_cmd_report(int argc, char **argv);
int tq_cmd_plot(int argc, char **argv);
int tq_cmd_export(int argc, char **argv);
int tq_cmd_train(int argc, char **argv);
int tq_cmd_eval(int argc, char **argv);
int tq_cmd_learn(int argc, char **argv);
int tq_cmd_select(int argc, char **argv);

/* BENCH-PROTOS: benchmarks run by tq_cmd_bench (argv[0] is the benchmark name) */
int tq_bench_env(int argc, char **argv);
int tq_bench_render(int argc, char **argv);
int tq_bench_nn(int argc, char **argv);
int tq_bench_fx(int argc, char **argv);
int tq_bench_train(int argc, char **argv);

#endif /* TINYQ_CMDS_H */
