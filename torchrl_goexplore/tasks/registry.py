"""Tasks by name: every named :class:`~torchrl_goexplore.tasks.base.Task` subclass.

A task is known as soon as its class is defined: the built-in ones when
:mod:`torchrl_goexplore.tasks` imports its modules, a user's own wherever it is defined
(a script, a test file). There is no registry to fill: the lookup walks the subclasses.

Examples:
    >>> from torchrl_goexplore.tasks import get_task, task_names
    >>> "montezuma" in task_names()
    True
    >>> get_task("montezuma").frames_per_step
    4
    >>> get_task("chess")
    Traceback (most recent call last):
    ...
    torchrl_goexplore.tasks.base.TaskError: unknown task 'chess'; the tasks are ...
"""

from __future__ import annotations

from torchrl_goexplore.tasks.base import Task, TaskError

__all__ = ["get_task", "task_classes", "task_names"]


def _subclasses(cls: type[Task]) -> list[type[Task]]:
    out = []
    for sub in cls.__subclasses__():
        out += [sub, *_subclasses(sub)]
    return out


def task_classes() -> dict[str, type[Task]]:
    """Every named task class by its name.

    Raises:
        TaskError: two classes share a name.
    """
    classes: dict[str, type[Task]] = {}
    for cls in _subclasses(Task):
        if not cls.name:
            continue  # a family base class such as AtariTask
        other = classes.get(cls.name)
        if other is not None and other is not cls:
            raise TaskError(
                f"task name {cls.name!r} is used by both {other.__module__}.{other.__name__} "
                f"and {cls.__module__}.{cls.__name__}"
            )
        classes[cls.name] = cls
    return classes


def get_task(name: str) -> Task:
    """The task ``name`` (tasks hold no state: each call makes a fresh one).

    Raises:
        TaskError: an unknown name (naming the known ones).
    """
    classes = task_classes()
    if name not in classes:
        raise TaskError(f"unknown task {name!r}; the tasks are {tuple(sorted(classes))}")
    return classes[name]()


def task_names() -> tuple[str, ...]:
    """The known task names, sorted."""
    return tuple(sorted(task_classes()))
