"""The MuJoCo race: the job behind `apprentice race`, its summary table, the MuJoCo Fig. 7."""
