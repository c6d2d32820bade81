# How the planner's NLP is evaluated (pipeline/method/codegen.py). Speed only: compiled and interpreted
# solves are bit-identical, so this block is bookkeeping (not in a trial's config hash).
mode: ${oc.env:CASI_NLP_CODEGEN,auto}   # auto: compile with a C compiler if found (cached); off: interpret
cache_dir: ${oc.env:CASI_NLP_CACHE,null} # null: $XDG_CACHE_HOME or ~/.cache, then casi-repro/nlp
compiler: cc
flags: [-O2, -ffp-contract=off]          # -ffp-contract=off: no fused multiply-add, same roundings
wait: false                              # true: wait for a library instead of solving interpreted meanwhile
background_builds: 1                     # compilers in the background at once, machine-wide (~1 GB each)
