# The four scenarios of the paper's evaluation and the flexible task (docs/scenarios.md).
description: the paper's scenarios (a) and (b), the U trap and the low passage
scenarios: [cluttered, pipe, low_passage, u_trap]
