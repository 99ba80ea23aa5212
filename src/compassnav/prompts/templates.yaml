# The paper's Appendix prompt tables (compassnav-paper.tex, "PROMPTS"), copied verbatim,
# typos and stray quotes included ("dont", "Finaly", the trailing '"' of the system
# prompt, the ")" after {goal} in the IIN prompt): they are what the authors' models saw.
# Placeholders: {goal} (ObjectNav: goal.upper(); IIN: goal['name'] as given) and
# {num_arrows} (= num_actions - 1: action 0, turn around, has no arrow).
# {goal} is filled with the category's display name (potted_plant -> potted plant).
# Bump `version` on any wording or rendering change; the loader appends a hash of the texts.
# v2: display names instead of underscored category ids.
version: paper-appendix-v2
templates:
  objectnav: {system: objectnav_system.txt, user: objectnav_user.txt, goal_case: upper}
  iin: {system: iin_system.txt, user: iin_user.txt, goal_case: as_is}
  stop_objectnav: {system: stop_objectnav_system.txt, user: stop_objectnav_user.txt, goal_case: upper}
  stop_iin: {system: stop_iin_system.txt, user: stop_iin_user.txt, goal_case: as_is}
